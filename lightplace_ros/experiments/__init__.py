"""Paper section VI experiments: study definitions, a resumable parallel runner, a results CSV,
figures and a markdown summary. Pure orchestration over ``core.mission.run_mission``; no rclpy.

Modules: ``studies`` (what to run), ``runner`` (resume; the local process pool), ``ray_engine``
(Ray tasks on a cluster), ``results`` (the CSV), ``figures`` (PNG plots), ``summary``
(improvement numbers and ``summary.md``).
"""
