# Realistic warehouse: 100x100 cells of 0.35 m (35.00 m square), issue 34.
# Written by `python -m lightplace_ros.core.light.warehouse 100` (core/light/warehouse.py; a test keeps it equal).
# Scaling rule (a real hall, not level A's clutter per area): racks 1.05 m deep in columns
# along y, 2.8 m aisles, a 2.1 m perimeter aisle, runs of at most 10.5 m cut by 2.1 m cross
# aisles; high-bay target lights on a k x k grid 5 m apart (k = round(side / 5 m)), moved
# into the nearest aisle when on a rack; as many configured lights as target lights; one
# bright unknown source (window, door) per 20 m of wall, seeded, brightness 0.5; light
# cut-off 10 m, where a full-brightness light falls to the sensor noise (sqrt(P / sigma)).
# Counts here: 24 racks, 49 target and configured lights, 7 unknown sources.
name: warehouse100
grid: [100, 100]
spacing: 0.35
n_unknown_lights: 7
n_configured_lights: 49
unknown_brightness: 0.5
reflectivity: 0.35
light_cutoff: 10.0
obstacles:
- box: [4.025, 6.475, 1.05, 8.75]
- box: [4.025, 17.325, 1.05, 8.75]
- box: [4.025, 28.175, 1.05, 8.75]
- box: [7.875, 6.475, 1.05, 8.75]
- box: [7.875, 17.325, 1.05, 8.75]
- box: [7.875, 28.175, 1.05, 8.75]
- box: [11.725, 6.475, 1.05, 8.75]
- box: [11.725, 17.325, 1.05, 8.75]
- box: [11.725, 28.175, 1.05, 8.75]
- box: [15.575, 6.475, 1.05, 8.75]
- box: [15.575, 17.325, 1.05, 8.75]
- box: [15.575, 28.175, 1.05, 8.75]
- box: [19.425, 6.475, 1.05, 8.75]
- box: [19.425, 17.325, 1.05, 8.75]
- box: [19.425, 28.175, 1.05, 8.75]
- box: [23.275, 6.475, 1.05, 8.75]
- box: [23.275, 17.325, 1.05, 8.75]
- box: [23.275, 28.175, 1.05, 8.75]
- box: [27.125, 6.475, 1.05, 8.75]
- box: [27.125, 17.325, 1.05, 8.75]
- box: [27.125, 28.175, 1.05, 8.75]
- box: [30.975, 6.475, 1.05, 8.75]
- box: [30.975, 17.325, 1.05, 8.75]
- box: [30.975, 28.175, 1.05, 8.75]
target_lights:
- [2.5, 2.5]
- [5.95, 2.5]
- [13.65, 2.5]
- [17.5, 2.5]
- [21.35, 2.5]
- [29.05, 2.5]
- [32.5, 2.5]
- [2.5, 7.5]
- [5.95, 7.5]
- [13.65, 7.5]
- [17.5, 7.5]
- [21.35, 7.5]
- [29.05, 7.5]
- [32.5, 7.5]
- [2.5, 12.5]
- [7.5, 12.5]
- [12.5, 12.5]
- [17.5, 12.5]
- [22.5, 12.5]
- [27.5, 12.5]
- [32.5, 12.5]
- [2.5, 17.5]
- [5.95, 17.5]
- [13.65, 17.5]
- [17.5, 17.5]
- [21.35, 17.5]
- [29.05, 17.5]
- [32.5, 17.5]
- [2.5, 22.5]
- [7.5, 22.5]
- [12.5, 22.5]
- [17.5, 22.5]
- [22.5, 22.5]
- [27.5, 22.5]
- [32.5, 22.5]
- [2.5, 27.5]
- [5.95, 27.5]
- [13.65, 27.5]
- [17.5, 27.5]
- [21.35, 27.5]
- [29.05, 27.5]
- [32.5, 27.5]
- [2.5, 32.5]
- [5.95, 32.5]
- [13.65, 32.5]
- [17.5, 32.5]
- [21.35, 32.5]
- [29.05, 32.5]
- [32.5, 32.5]
