"""The evaluate -> report contract, round trip: a real (tiny) evaluation written by ``harness.evaluate``,
read by ``harness.reporting.load_results``, checked column by column against ``docs/data-contracts.md``.

The documented columns are parsed from the tables of the markdown file, so the test fails as
soon as the code (writer or reader) and the document disagree on a name, its order or its type.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from harness import cli
from harness.config import REPO_ROOT
from harness.reasons import ENDED_LABELS, mission_success
from harness.reporting.io import EPISODES_SCHEMA, MISSIONS_SCHEMA, TRAJECTORIES_SCHEMA, TRIALS_SCHEMA, load_results

DOC = REPO_ROOT / "docs" / "data-contracts.md"
_ROW = re.compile(r"^\|\s*`([^`]+)`\s*\|\s*(str|int|float|bool|dict|list)(\?)?\s*\|")


def documented_tables(text: str) -> dict[str, list[tuple[str, str, bool]]]:
    """``### `file` `` heading -> [(column, type, optional)] from the markdown tables under it."""
    tables: dict[str, list[tuple[str, str, bool]]] = {}
    current = None
    for line in text.splitlines():
        if line.startswith("#"):
            names = re.findall(r"`([^`]+)`", line) if line.startswith("### ") else []
            current = names[0] if names else None
            if current is not None:
                tables[current] = []
            continue
        m = _ROW.match(line)
        if m and current is not None:
            tables[current].append((m.group(1), m.group(2), m.group(3) == "?"))
    return {k: v for k, v in tables.items() if v}


DOCUMENTED = documented_tables(DOC.read_text())


def _kind(dtype) -> str:
    """The contract's type name of a pandas column dtype."""
    if pd.api.types.is_bool_dtype(dtype):
        return "bool"
    if pd.api.types.is_integer_dtype(dtype):
        return "int"
    if pd.api.types.is_float_dtype(dtype):
        return "float"
    if pd.api.types.is_string_dtype(dtype) or pd.api.types.is_object_dtype(dtype):
        return "str"
    raise AssertionError(f"unexpected dtype {dtype}")


def _json_kind(value) -> str:
    return {dict: "dict", list: "list", str: "str", bool: "bool", int: "int", float: "float"}[type(value)]


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("contract") / "results"
    argv = ["evaluate", "--policy", "scripted", "--trials", "2", "--scenarios", "scenario1/a", "--out", str(out)]
    assert cli.main(argv) == 0
    return out


def test_the_document_has_a_table_per_file():
    expected = {"trials.parquet", "trajectories.parquet", "missions.csv", "summary.csv", "meta.json", "episodes.csv"}
    assert expected <= set(DOCUMENTED), f"tables found in {DOC.name}: {sorted(DOCUMENTED)}"
    for name, rows in DOCUMENTED.items():
        cols = [c for c, _, _ in rows]
        assert len(cols) == len(set(cols)), f"{name}: a column is documented twice: {cols}"


@pytest.mark.parametrize("name", ["trials.parquet", "trajectories.parquet", "missions.csv", "summary.csv"])
def test_written_tables_match_the_document(results, name):
    doc = DOCUMENTED[name]
    df = pd.read_parquet(results / name) if name.endswith(".parquet") else pd.read_csv(results / name)
    assert list(df.columns) == [c for c, _, _ in doc], f"{name}: written columns differ from {DOC.name}"
    for (col, kind, _), dtype in zip(doc, df.dtypes):
        assert _kind(dtype) == kind, f"{name}: {col} is written as {dtype}, documented as {kind}"
    if name == "trials.parquet":  # the csv twin has the same columns in the same order
        assert list(pd.read_csv(results / "trials.csv").columns) == list(df.columns)


@pytest.mark.parametrize(
    "name, schema",
    [
        ("trials.parquet", TRIALS_SCHEMA),
        ("trajectories.parquet", TRAJECTORIES_SCHEMA),
        ("missions.csv", MISSIONS_SCHEMA),
        ("episodes.csv", EPISODES_SCHEMA),
    ],
)
def test_reader_schemas_match_the_document(name, schema):
    required = [(c, k) for c, k, optional in DOCUMENTED[name] if not optional]
    assert list(schema.items()) == required, f"harness/reporting/io.py's schema for {name} differs from {DOC.name}"


def test_training_writes_the_documented_episode_columns():
    from harness.randomize import EPISODE_PARAMETER_COLUMNS
    from harness.train import EPISODE_COLUMNS

    assert EPISODE_COLUMNS == [c for c, _, optional in DOCUMENTED["episodes.csv"] if not optional]
    # a randomised run appends the drawn values (tests/test_randomize.py writes such a file)
    assert list(EPISODE_PARAMETER_COLUMNS) == [c for c, _, optional in DOCUMENTED["episodes.csv"] if optional]


def test_meta_keys_match_the_document(results):
    meta = json.loads((results / "meta.json").read_text())
    doc = {k: (kind, optional) for k, kind, optional in DOCUMENTED["meta.json"]}
    assert set(meta) <= set(doc), f"meta.json keys not in {DOC.name}: {sorted(set(meta) - set(doc))}"
    missing = [k for k, (_, optional) in doc.items() if not optional and k not in meta]
    assert not missing, f"documented meta.json keys not written: {missing}"
    for k, v in meta.items():
        kind = doc[k][0]
        assert v is None and kind == "dict" or _json_kind(v) == kind or (kind == "float" and isinstance(v, int)), (
            f"meta.json {k}={v!r} is not {kind}"
        )


def test_report_layer_reads_the_evaluation_back(results, tmp_path):
    folder = load_results(results)
    assert folder.problems == []
    assert folder.missions is not None and folder.trajectories_file is not None and folder.meta is not None
    written = pd.read_parquet(results / "trials.parquet")
    pd.testing.assert_frame_equal(folder.trials[written.columns], written, check_dtype=False)
    t = folder.trials
    assert len(t) == 2 and set(t["termination_reason"]) <= set(ENDED_LABELS)
    for _, r in t.iterrows():
        assert r["success"] == mission_success([c == "1" for c in r["reached_mask"]])
        assert len(r["reached_mask"]) == r["n_subgoals"] + 1
    # the same folder with only trials.csv reads the same values (text columns stay text: "0111")
    csv_only = tmp_path / "csv_only"
    shutil.copytree(results, csv_only)
    (csv_only / "trials.parquet").unlink()
    again = load_results(csv_only).trials
    pd.testing.assert_frame_equal(again[written.columns], folder.trials[written.columns], check_dtype=False)


def test_folders_of_older_versions_read_with_todays_reason_labels(results, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(results, old)
    (old / "trials.parquet").unlink()
    t = pd.read_csv(old / "trials.csv", dtype={"reached_mask": str})
    legacy = ["goal_reached", "fuel_empty"][: len(t)]
    t["termination_reason"] = legacy
    t.to_csv(old / "trials.csv", index=False)
    assert list(load_results(old).trials["termination_reason"]) == ["success", "fuel"][: len(t)]


def test_recorded_command_names_the_console_script_not_the_machines_path():
    from harness.provenance import command_line

    assert (
        command_line(["/home/me/venv/bin/uav-harness", "evaluate", "--trials", "3"])
        == "uav-harness evaluate --trials 3"
    )
    assert command_line(["reports/x/script.py", "--csv", "a.csv"]) == "reports/x/script.py --csv a.csv"
