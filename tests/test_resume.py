"""The one resume mechanism (rovtrack.experiment.resume) and its two users: reproduce, sweeps."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rovtrack.config import load_scenario
from rovtrack.experiment import resume
from rovtrack.experiment.sweep import engine, spec
from rovtrack.study.reproduce import RUN_FILE, Job, reproduce

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "spiral_none_clean.yaml"
SHORT = ("sim.duration=1",)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CONFIG, list(SHORT))


# --------------------------------------------------------------------------- the mechanism


def test_key_hashes_scenario_and_code(scenario):
    key = resume.run_key(scenario, "code")
    assert len(key) == 16 and int(key, 16) >= 0
    assert resume.run_key(scenario, "code") == key
    assert resume.run_key(scenario, "other code") != key
    assert resume.run_key(load_scenario(CONFIG, [*SHORT, "mpc.horizon=5"]), "code") != key
    assert resume.run_key(scenario) == resume.run_key(scenario, None)  # the code version


def test_record_round_trip(tmp_path):
    path = tmp_path / "deep" / "r.json"
    rec = resume.Record("abc", "diverged", "too far", {"metrics": {"err_mean": 1.5}, "n": [1, 2]})
    assert resume.write(path, rec) == path
    assert resume.read(path) == rec
    on_disk = json.loads(path.read_text())
    assert on_disk == {"key": "abc", "status": "diverged", "error": "too far",
                       "metrics": {"err_mean": 1.5}, "n": [1, 2]}
    assert [p.name for p in path.parent.iterdir()] == ["r.json"]  # no temporary file left


@pytest.mark.parametrize(
    "text",
    ["{not json", "[1, 2]", '{"status": "ok"}', '{"key": "abc"}', '{"key": "abc", "status": "done"}',
     '{"key": 3, "status": "ok"}', '{"key": "abc", "status": "ok", "error": 1}'],
)
def test_an_invalid_record_is_none(tmp_path, text):
    path = tmp_path / "r.json"
    path.write_text(text)
    assert resume.read(path) is None
    assert not resume.is_done(path, "abc")


def test_record_checks_its_fields():
    with pytest.raises(ValueError, match="status"):
        resume.Record("k", "done")
    with pytest.raises(ValueError, match="must not hold key"):
        resume.Record("k", "ok", data={"key": "other"})


def test_is_done(tmp_path):
    path, out = tmp_path / "run.json", tmp_path / "log.h5"
    assert not resume.is_done(path, "k")  # no record
    resume.write(path, resume.Record("k", "ok"))
    assert resume.is_done(path, "k")  # same key: skipped
    assert not resume.is_done(path, "changed")  # changed config or code: run again
    assert not resume.is_done(path, "k", [out])  # an output missing: run again
    out.write_bytes(b"")
    assert resume.is_done(path, "k", [out])
    resume.write(path, resume.Record("k", "diverged", "reason"))
    assert resume.is_done(path, "k", [out])  # a diverged run is a result
    resume.write(path, resume.Record("k", "error", "RuntimeError: boom"))
    assert not resume.is_done(path, "k", [out])  # a run that raised is retried


# --------------------------------------------------------------------------- reproduce


def test_reproduce_resumes_by_its_run_record(tmp_path, scenario):
    results = tmp_path / "results"
    job = Job("short", CONFIG, SHORT)
    out = results / job.name

    def status(j: Job = job, force: bool = False) -> list[str]:
        return [r.status for r in reproduce([j], results, n_workers=1, force=force)]

    assert status() == ["ran"]
    rec = resume.read(out / RUN_FILE)
    assert rec is not None and rec.key == resume.run_key(scenario) and rec.status == "ok"
    assert rec.data["name"] == "short" and rec.data["overrides"] == list(SHORT)
    assert status() == ["skipped"]  # same key, outputs there
    assert status(force=True) == ["ran"]
    for name in ("log.h5", "metrics.csv"):  # an output lost: run again
        (out / name).unlink()
        assert status() == ["ran"]
        assert status() == ["skipped"]
    assert status(Job(job.name, CONFIG, (*SHORT, "mpc.horizon=5"))) == ["ran"]  # changed key
    assert status() == ["ran"]  # back to the original
    resume.write(out / RUN_FILE, resume.Record(rec.key, "error", "RuntimeError: boom"))
    assert status() == ["ran"]  # an error record is retried
    assert status() == ["skipped"]


# --------------------------------------------------------------------------- sweep


def test_sweep_resumes_by_its_point_records(tmp_path, scenario):
    p = spec.plan(scenario, {"seed": [0, 1]}, code="t")
    out = tmp_path / "sweep"
    done: list[str] = []

    def computed() -> list[str]:
        done.clear()
        engine.run_sweep(p, out, workers=1, on_point=lambda rec: done.append(rec.key))
        return sorted(done)

    keys = sorted(pt.key for pt in p.points)
    assert computed() == keys
    for pt in p.points:
        rec = resume.read(out / "points" / f"{pt.key}.json")
        assert rec is not None and rec.key == pt.key == resume.run_key(pt.scenario, "t")
        assert rec.status == "ok" and rec.data["params"] == pt.params
    assert computed() == []  # same keys: skipped
    first = p.points[0].key
    record = out / "points" / f"{first}.json"
    resume.write(record, resume.Record("another key", "ok"))  # a record not of this point
    assert computed() == [first]
    resume.write(record, resume.Record(first, "error", "RuntimeError: boom"))
    assert computed() == [first]  # an error record is retried
    assert computed() == []
