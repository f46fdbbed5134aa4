"""Monte Carlo studies (appell.control.study): tasks, seeds, reproducibility across
schedulers (single process, a LocalCluster), failed runs as rows, CSV and plot."""
import csv
import math
import struct

import numpy as np
import pytest

from appell.control import study as st
from appell.control.study import StudyResult, run_study, sample_seed, study_tasks
from appell.control.study_plot import plot_study
from appell.errors import AppellError

SHORT = {"robot": "amigobot", "trajectory": "figure8", "samples": 4, "mismatch": 0.3,
         "seed": 0, "duration": 6.0, "check_slip": False, "progress": False}
CONTROLLERS = ("computed-torque", "adaptive")
PLANT = ("l2", "m1", "m3", "Iz1", "Ix1", "Iz3", "h3")


def bits(v):
    """A value compared to the last bit (floats by their bytes: nan == nan, -0 != 0)."""
    if isinstance(v, float):
        return ("f", struct.pack("<d", v))
    return (type(v).__name__, v)


def assert_same_rows(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert list(ra) == list(rb)
        assert {k: bits(v) for k, v in ra.items()} == {k: bits(v) for k, v in rb.items()}, \
            (ra, rb)


@pytest.fixture(scope="module")
def cluster():
    from dask.distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as c:
        yield c


@pytest.fixture(scope="module")
def single() -> StudyResult:
    return run_study(controllers=CONTROLLERS, scheduler="single", **SHORT)


# -- tasks and seeds -----------------------------------------------------------------
def test_sample_seed_is_the_spawned_child():
    children = np.random.SeedSequence(7).spawn(5)
    for i, child in enumerate(children):
        assert sample_seed(7, i) == int(child.generate_state(1, np.uint64)[0]) >> 1
        assert 0 <= sample_seed(7, i) < 2 ** 63


def test_tasks_share_the_plant_per_sample_and_follow_the_seed():
    tasks = study_tasks("computed-torque,adaptive", 3, 0.3, 5)
    assert [(t.sample, t.controller) for t in tasks] == [
        (i, c) for i in range(3) for c in CONTROLLERS]
    assert [t.index for t in tasks] == list(range(6))
    seeds = [t.seed for t in tasks]
    assert seeds[0::2] == seeds[1::2]                       # same plant for both controllers
    assert len(set(seeds)) == 3
    assert study_tasks(CONTROLLERS, 3, 0.3, 5) == tasks     # deterministic
    assert {t.seed for t in study_tasks(CONTROLLERS, 3, 0.3, 6)}.isdisjoint(seeds)
    # more samples leave the first ones unchanged
    assert study_tasks(CONTROLLERS, 5, 0.3, 5)[:6] == tasks


def test_gains_grid_tasks():
    tasks = study_tasks(["pd"], 2, 0.1, 0, gains_grid={"k_p": [16, 25], "k_d": [8]})
    assert [(t.sample, t.gains_index, dict(t.gains)) for t in tasks] == [
        (0, 0, {"k_p": 16.0, "k_d": 8.0}), (0, 1, {"k_p": 25.0, "k_d": 8.0}),
        (1, 0, {"k_p": 16.0, "k_d": 8.0}), (1, 1, {"k_p": 25.0, "k_d": 8.0})]
    assert tasks[0].gains_object().k_p == 16.0 and tasks[0].gains_object().k_x == 3.0
    listed = study_tasks(["pd"], 1, 0.1, 0, gains_grid=[{"k_p": 9}, st.Gains(k_d=4.0)])
    assert dict(listed[1].gains)["k_d"] == 4.0


@pytest.mark.parametrize("args, message", [
    ((["nope"], 2, 0.3, 0), "unknown controller"),
    ((["pd", "pd"], 2, 0.3, 0), "twice"),
    (([], 2, 0.3, 0), "at least one"),
    ((["pd"], -1, 0.3, 0), "samples"),
    ((["pd"], 2, 1.0, 0), "mismatch"),
    ((["pd"], 2, 0.3, -3), "seed"),
    ((["pd"], 2, 0.3, 0, {"k_q": [1]}), "no gain k_q"),
    ((["pd"], 2, 0.3, 0, {"k_p": []}), "no values"),
])
def test_tasks_are_checked(args, message):
    with pytest.raises(AppellError, match=message):
        study_tasks(*args)


def test_run_study_checks_before_starting():
    with pytest.raises(AppellError):
        run_study(scheduler="single", **{**SHORT, "robot": "no-such-robot"})
    with pytest.raises(AppellError, match="options"):
        run_study(scheduler="single", options={"gains": None}, **SHORT)
    with pytest.raises(AppellError, match="trajectory"):
        run_study(scheduler="single", **{**SHORT, "trajectory": "spiral"})


# -- a study, single process ---------------------------------------------------------
def test_single_rows(single):
    rows = single.rows
    assert [(r["sample"], r["controller"]) for r in rows] == [
        (i, c) for i in range(4) for c in CONTROLLERS]
    assert all(r["error"] is None for r in rows)
    for i in range(4):
        a, b = rows[2 * i], rows[2 * i + 1]
        assert {k: a[k] for k in PLANT} == {k: b[k] for k in PLANT}      # one plant per sample
        assert a["seed"] == b["seed"] == sample_seed(0, i)
        assert a["rms_position_error_m"] != b["rms_position_error_m"]
    assert len({rows[2 * i]["m3"] for i in range(4)}) == 4                # plants differ
    assert all(r["slip_events"] is None for r in rows)
    assert all(0 < r["rms_position_error_m"] < 0.01 for r in rows)
    assert single.plant_columns == PLANT
    assert single.timing["experiments"] == 8 and single.timing["workers"] == 1
    text = single.summary()
    assert "computed-torque" in text and "adaptive" in text and "not checked" in text
    assert f": {', '.join(PLANT)}\n" in text and "drawn within" in text   # what was drawn


def test_same_seed_same_rows_other_seed_other_plants(single):
    again = run_study(controllers=CONTROLLERS, scheduler="single", **SHORT)
    assert_same_rows(single.rows, again.rows)
    other = run_study(controllers=CONTROLLERS, scheduler="single", **{**SHORT, "seed": 1})
    assert all(a["m3"] != b["m3"] for a, b in zip(single.rows, other.rows))
    fewer = run_study(controllers=CONTROLLERS, scheduler="single", **{**SHORT, "samples": 2})
    assert_same_rows(single.rows[:4], fewer.rows)


def test_the_tracking_experiment_is_what_runs(single):
    from appell.control.tracking import tracking_experiment
    r = single.rows[3]
    exp = tracking_experiment("amigobot", "figure8", "adaptive", mismatch=0.3, seed=r["seed"],
                              duration=6.0, check_slip=False)
    assert exp.metrics["rms_position_error_m"] == r["rms_position_error_m"]
    assert exp.plant_parameters == {k: r[k] for k in PLANT}


def test_gains_grid_doubles_the_rows(single):
    grid = run_study(controllers=CONTROLLERS, scheduler="single", gains_grid={"k_p": [16, 25]},
                     **SHORT)
    assert len(grid.rows) == 2 * len(single.rows)
    assert grid.gain_columns == ("k_p",)
    assert [r["k_p"] for r in grid.rows[:4]] == [16.0, 25.0, 16.0, 25.0]
    default = [{k: v for k, v in r.items() if k != "k_p" and k != "gains"}
               for r in grid.rows if r["k_p"] == 25.0]
    base = [{k: v for k, v in r.items() if k != "gains"} for r in single.rows]
    assert_same_rows(default, base)                    # k_p = 25 is the default gain
    assert [lab for lab, _ in grid.groups()] == [
        "computed-torque k_p=16", "computed-torque k_p=25", "adaptive k_p=16", "adaptive k_p=25"]


def _diverging():
    """Adaptive with an infinite adaptation rate diverges at once; computed torque runs."""
    return run_study(controllers=CONTROLLERS, scheduler="single",
                     gains_grid=[{}, {"adapt": math.inf}], **{**SHORT, "samples": 2})


def test_a_diverged_run_is_an_error_row():
    res = _diverging()
    bad = [r for r in res.rows if r["error"]]
    assert [(r["controller"], r["gains"]) for r in bad] == [("adaptive", 1)] * 2
    assert all("diverged" in r["error"] for r in bad)
    assert all("rms_position_error_m" not in r for r in bad)
    assert all(r["m3"] == res.rows[0 if r["sample"] == 0 else 4]["m3"] for r in bad)
    assert "2 failed: the closed loop diverged" in res.summary()


def test_any_exception_is_an_error_row(monkeypatch, single):
    from appell.control import tracking
    real = tracking.tracking_experiment

    def flaky(*args, seed, **kw):
        if seed == sample_seed(0, 1):
            raise ZeroDivisionError("boom")
        return real(*args, seed=seed, **kw)

    monkeypatch.setattr(tracking, "tracking_experiment", flaky)
    res = run_study(controllers=CONTROLLERS, scheduler="single", **SHORT)
    assert [r["error"] for r in res.rows] == [None, None, "ZeroDivisionError: boom",
                                              "ZeroDivisionError: boom"] + [None] * 4
    assert_same_rows([r for r in res.rows if not r["error"]],
                     [r for r in single.rows if r["sample"] != 1])


def test_slip_check():
    res = run_study(controllers=("computed-torque",), scheduler="single",
                    **{**SHORT, "samples": 1, "check_slip": True})
    r = res.rows[0]
    assert r["slip_events"] == 0 and 0 < r["peak_friction_use"] < 1
    assert "0.0%" in res.summary()


# -- the same rows on a cluster --------------------------------------------------------
def test_cluster_gives_the_same_rows_bit_for_bit(cluster, single):
    res = run_study(controllers=CONTROLLERS, scheduler=cluster.scheduler_address, chunk=3,
                    **SHORT)
    assert_same_rows(single.rows, res.rows)
    assert res.timing["workers"] == 2 and res.timing["chunks"] == 3
    assert len(res.info["pids"]) >= 1 and res.info["backends"] == single.info["backends"]
    assert res.scheduler == cluster.scheduler_address


def test_cluster_error_rows_and_chunks_of_one(cluster):
    from dask.distributed import Client
    with Client(cluster) as client:
        res = run_study(controllers=CONTROLLERS, scheduler=client, chunk=1,
                        gains_grid=[{}, {"adapt": math.inf}], **{**SHORT, "samples": 2})
        assert client.status == "running"                   # a given client stays open
    assert_same_rows(_diverging().rows, res.rows)
    assert res.timing["chunks"] == 8


def test_default_local_cluster(single):
    res = run_study(controllers=CONTROLLERS, scheduler="local", workers=2,
                    **{**SHORT, "samples": 2})
    assert_same_rows(single.rows[:4], res.rows)
    assert res.scheduler == "LocalCluster" and res.timing["workers"] == 2


def test_a_path_that_cannot_be_tracked_stops_the_study(tmp_path, cluster):
    wild = tmp_path / "wild.csv"
    wild.write_text("t,x,y\n0,0,0\n0.1,50,0\n0.2,50,50\n0.3,0,50\n0.4,0,0\n0.5,20,20\n"
                    "0.6,0,0\n")
    for scheduler in ("single", cluster.scheduler_address):
        with pytest.raises(AppellError, match="cannot be made feasible"):
            run_study(controllers=CONTROLLERS, scheduler=scheduler,
                      **{**SHORT, "trajectory": str(wild), "duration": None})


# -- files ---------------------------------------------------------------------------
def test_csv_round_trip(tmp_path, single):
    res = _diverging()
    path = tmp_path / "study.csv"
    res.to_csv(path)
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        table = list(reader)
    assert header[:12] == ["sample", "controller", "gains", "adapt", "seed", *PLANT]
    assert header[12] == "rms_position_error_m" and header[-1] == "error"
    assert {"peak_torque_Nm", "energy_J", "slip_events", "saturated_fraction"} <= set(header)
    assert header == res.columns and len(table) == len(res.rows)
    for line, row in zip(table, res.rows):
        cells = dict(zip(header, line))
        assert int(cells["sample"]) == row["sample"] and int(cells["seed"]) == row["seed"]
        assert cells["slip_events"] == ""
        assert float(cells["adapt"]) == row["adapt"]
        if row["error"]:
            assert cells["rms_position_error_m"] == "" and "diverged" in cells["error"]
        else:
            assert cells["error"] == ""
            for k in ("rms_position_error_m", "energy_J", *PLANT):
                assert float(cells[k]) == row[k]                    # exact
    single.to_csv(path)
    assert path.read_text().splitlines()[0].split(",")[:11] == ["sample", "controller", "gains",
                                                               "seed", *PLANT]


def test_plot_is_a_png(tmp_path, single):
    path = tmp_path / "study.png"
    plot_study(single, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    path2 = tmp_path / "failed.png"
    plot_study(_diverging(), path2)                          # a group with failed runs
    assert path2.read_bytes()[:4] == b"\x89PNG"
