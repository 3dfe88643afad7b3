from secmpc_casadi.sims.reporting import print_summary
from secmpc_casadi.sims.scenario import ViewedWorld


class FakeViewer:
    def __init__(self, running=True):
        self.running = running
        self.syncs = 0

    def is_running(self):
        return self.running

    def sync(self):
        self.syncs += 1


class FakeWorld:
    def __init__(self):
        self.steps = []

    def step(self, time, duration):
        self.steps.append((time, duration))

    def task_error(self):
        return 0.25


def test_the_viewer_is_synced_after_every_world_step():
    world, viewer = FakeWorld(), FakeViewer()
    shown = ViewedWorld(world, viewer)
    shown.step(0.0, 0.03)
    shown.step(0.03, 0.06)
    assert world.steps == [(0.0, 0.03), (0.03, 0.06)] and viewer.syncs == 2
    assert shown.task_error() == 0.25  # every other call goes to the world


def test_a_closed_viewer_is_not_synced_and_the_run_goes_on():
    world, viewer = FakeWorld(), FakeViewer(running=False)
    ViewedWorld(world, viewer).step(0.0, 0.03)
    assert world.steps == [(0.0, 0.03)] and viewer.syncs == 0


def test_the_summary_says_when_the_clock_is_a_slower_computers(capsys):
    summary = {
        "scenario": "pushing",
        "seed": 0,
        "kinematic": False,
        "success": True,
        "completion_time": 9.0,
        "phase_progressions": 4,
        "backtracks": 0,
        "missed_waypoints": 0,
        "fallbacks": 0,
        "interventions": [],
        "cycle_ms": {"median": 2.0, "p99": 5.0, "max": 9.0},
        "cycles": 300,
        "final_task_error": 0.0,
        "realtime": True,
        "late_cycles": 1,
        "deadline_misses": 2,
        "subproblem_ms": {},
    }
    print_summary({**summary, "compute_scale": 3.0})
    assert "honest clock of a computer 3 times slower: 1 late cycles, 2 deadline" in (
        capsys.readouterr().out
    )
    print_summary(summary)
    assert "honest clock: 1 late cycles" in capsys.readouterr().out
