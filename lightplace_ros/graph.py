"""The simulated-mission node graph: which node processes, with which parameters.

Used by ``lightplace graph`` and the sim-in-the-loop tests. Pure description plus a runner on
top of ``lightplace_ros.launcher``; the nodes themselves live in ``lightplace_ros/nodes``.
"""
from __future__ import annotations

import json
import os
import re
import tempfile
from dataclasses import asdict, replace
from pathlib import Path
from typing import Callable

from lightplace_ros.core.checkpoint import remove_checkpoint
from lightplace_ros.core.settings import MissionSettings
from lightplace_ros.launcher import Launcher, NodeSpec
from lightplace_ros.ros_env import CPUS_ENV

#: what the mission monitor logs when the sim's pose of a step (published with its reading)
#: arrives: ``<STEP_DONE> <step> ...``
STEP_DONE = "measured step"
_STEP_LINE = re.compile(rf"^\[mission_monitor\] .*{STEP_DONE} (\d+)")

#: node name -> module, in start order
SIM_GRAPH = (
    ("sim", "lightplace_ros.nodes.sim_node"),
    ("light_sensor", "lightplace_ros.nodes.light_sensor_node"),
    ("belief", "lightplace_ros.nodes.belief_node"),
    ("planner", "lightplace_ros.nodes.planner_node"),
    ("placer", "lightplace_ros.nodes.placer_node"),
)

#: the nodes that checkpoint their state (the others rebuild theirs from topic history; the
#: light sensor's measurements then survive its death)
CHECKPOINTED = ("sim", "light_sensor", "planner", "placer")


#: on a 2-CPU machine the belief and the planner share one CPU and every other node the other
#: (issue 19). Belief, placer and planner each have work that runs beside another's, so two
#: of them must share. This pair keeps apart the placement and the plan the planner makes
#: ahead meanwhile, the belief's preparation of a re-configuration and the placer's and sim's
#: handling of its apply request, the sim's true light and the plan; what it gives up is the
#: plan beside the belief's messages for the trigger and viewers (~2 ms, they take turns).
#: Pairing belief and placer instead made each re-configuration step ~8 ms longer (their
#: turns in the apply window) for ~3 ms less per plain step. Left to the scheduler, two busy
#: processes often shared a CPU while the other idled, and a placement took 25-35 % more
#: CPU time in the node than in-process; pinned, about the same.
PAIRED_ON_ONE_CPU = ("belief", "planner")


def cpu_layout(names: list[str], cpus: set[int]) -> dict[str, set[int]]:
    """The CPU of each of the graph's node processes ``names``, given the ``cpus`` the run may
    use: with exactly two, ``PAIRED_ON_ONE_CPU`` on the lower and the rest on the higher;
    otherwise none (an empty dict: with more CPUs every piece of a step that runs beside
    another has one of its own, and one CPU leaves nothing to choose)."""
    if len(cpus) != 2:
        return {}
    low, high = sorted(cpus)
    return {name: {low} if name in PAIRED_ON_ONE_CPU else {high} for name in names}


def checkpoint_file(result_file: Path, node: str) -> Path:
    """Where ``node`` of the run writing ``result_file`` keeps its checkpoint."""
    return result_file.with_name(f"{node}_checkpoint.json")


def sim_graph_specs(settings: MissionSettings, result_file: Path,
                    record: str | Path | None = None,
                    trace_file: str | Path | None = None,
                    cpus: set[int] | None = None,
                    foxglove: int | None = None) -> list[NodeSpec]:
    """The five mission nodes plus the monitor that writes the result and ends the run;
    with ``record``, first a recorder writing every topic (and the settings) to that bag; with
    ``trace_file``, the five append their step events there (``nodes/trace.py``); with
    ``cpus``, each process is pinned as ``cpu_layout`` says for them.
    The nodes with state no topic can replay (sim, planner, placer) save it next to
    ``result_file`` (``<node>_checkpoint.json``, kept in two slot files ``.a`` and ``.b``)."""
    # ROS parameters are typed: a float field must cross as a double even when it is whole (4.0)
    params = {k: float(v) if isinstance(getattr(MissionSettings, k, None), float) else v
              for k, v in asdict(settings).items()}
    # next to the result: a node restarted in this run resumes from it
    own = {name: {"checkpoint_file": str(checkpoint_file(result_file, name))}
           for name in CHECKPOINTED}
    traced = {"trace_file": str(Path(trace_file).resolve())} if trace_file else {}
    specs = [NodeSpec(name=name, module=module, parameters={**params, **own.get(name, {}), **traced})
             for name, module in SIM_GRAPH]
    if record:
        # first, so it sees every message; on the run's end it drains and closes the bag on SIGINT
        specs.insert(0, NodeSpec(name="recorder", module="lightplace_ros.nodes.recorder_node",
                                 parameters={**params, "output": str(Path(record).resolve()),
                                             "mission_metadata": True, "overwrite": True}))
    specs.append(NodeSpec(name="mission_monitor", module="lightplace_ros.nodes.mission_monitor_node",
                          parameters={**params, "result_file": str(result_file)},
                          on_exit="shutdown"))
    if foxglove is not None:   # the live view on this port (``foxglove_view``)
        from lightplace_ros.foxglove_view import foxglove_spec
        specs.append(foxglove_spec(foxglove))
    layout = cpu_layout([spec.name for spec in specs], cpus or set())
    return [replace(spec, env={**spec.env, CPUS_ENV: ",".join(map(str, sorted(layout[spec.name])))})
            if spec.name in layout else spec for spec in specs]


def run_graph(settings: MissionSettings, timeout: float = 3600.0, echo=None,
              run_dir: str | Path | None = None, domain_id: int | None = None,
              record: str | Path | None = None,
              progress: Callable[[int], None] | None = None,
              trace_file: str | Path | None = None, pin_cpus: bool = True,
              foxglove: int | None = None) -> dict:
    """Run a simulated mission through the node graph; return the result JSON object.
    ``record``: also record the whole mission to this MCAP bag (closed when this returns).
    ``echo(line)`` gets every output line of every node; ``progress(step)`` is called when
    the sim has measured a step (the monitor's log line); ``trace_file``: the nodes' step
    events (``nodes/trace.py``); ``pin_cpus``: pin the node processes to this process's CPUs as ``cpu_layout`` says.

    Raises RuntimeError (naming the node) if a node dies or on timeout.
    """
    settings.validate()
    run_dir = Path(run_dir or tempfile.mkdtemp(prefix="lightplace_graph_"))
    result_file = run_dir / "result.json"
    # a new mission: checkpoints an earlier run left in a reused folder name another run, and
    # with all of them stale the sim and the placer would each wait for the other to say which
    result_file.unlink(missing_ok=True)
    for name in CHECKPOINTED:
        remove_checkpoint(checkpoint_file(result_file, name))

    def watch(line: str) -> None:
        if progress is not None and (step := _STEP_LINE.match(line)):
            progress(int(step.group(1)))
        if echo is not None:
            echo(line)

    cpus = os.sched_getaffinity(0) if pin_cpus else None
    specs = sim_graph_specs(settings, result_file, record, trace_file, cpus, foxglove)
    launcher = Launcher(specs, run_dir=run_dir,
                        echo=watch if echo or progress else None, domain_id=domain_id)
    with launcher:
        result = launcher.run(timeout=timeout)
    if not result.ok:
        raise RuntimeError(result.message + (f"\n{result.stderr_tail}" if result.stderr_tail else ""))
    return json.loads(result_file.read_text(encoding="utf-8"))
