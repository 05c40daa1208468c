# Realistic warehouse: 57x57 cells of 0.35 m (19.95 m square), issue 34.
# Written by `python -m lightplace_ros.core.light.warehouse 57` (core/light/warehouse.py; a test keeps it equal).
# Scaling rule (a real hall, not level A's clutter per area): racks 1.05 m deep in columns
# along y, 2.8 m aisles, a 2.1 m perimeter aisle, runs of at most 10.5 m cut by 2.1 m cross
# aisles; high-bay target lights on a k x k grid 5 m apart (k = round(side / 5 m)), moved
# into the nearest aisle when on a rack; as many configured lights as target lights; one
# bright unknown source (window, door) per 20 m of wall, seeded, brightness 0.5; light
# cut-off 10 m, where a full-brightness light falls to the sensor noise (sqrt(P / sigma)).
# Counts here: 8 racks, 16 target and configured lights, 4 unknown sources.
name: warehouse57
grid: [57, 57]
spacing: 0.35
n_unknown_lights: 4
n_configured_lights: 16
unknown_brightness: 0.5
reflectivity: 0.35
light_cutoff: 10.0
obstacles:
- box: [4.375, 5.425, 1.05, 6.65]
- box: [4.375, 14.175, 1.05, 6.65]
- box: [8.225, 5.425, 1.05, 6.65]
- box: [8.225, 14.175, 1.05, 6.65]
- box: [12.075, 5.425, 1.05, 6.65]
- box: [12.075, 14.175, 1.05, 6.65]
- box: [15.925, 5.425, 1.05, 6.65]
- box: [15.925, 14.175, 1.05, 6.65]
target_lights:
- [2.49375, 2.49375]
- [6.3, 2.49375]
- [14.0, 2.49375]
- [17.45625, 2.49375]
- [2.49375, 7.48125]
- [6.3, 7.48125]
- [14.0, 7.48125]
- [17.45625, 7.48125]
- [2.49375, 12.46875]
- [6.3, 12.46875]
- [14.0, 12.46875]
- [17.45625, 12.46875]
- [2.49375, 17.45625]
- [6.3, 17.45625]
- [14.0, 17.45625]
- [17.45625, 17.45625]
