import json

import pytest

from hoi_envs.metrics import table

RESULTS = {
    "GT": {
        "approach": {"gd": 0.012, "fs": 0.05, "iv": 2.5e-6, "id": 0.004, "cr": 0.1},
        "manipulation": {"gd": 0.01, "fs": 0.02, "iv": 1e-6, "id": 0.002, "cr": 0.2},
    },
    "Ours": {
        "approach": {"gd": 0.003, "fs": 0.01, "iv": 1e-7, "id": 0.001, "cr": 0.08, "success": 0.8},
        "manipulation": {"ttr": 0.9},
    },
}


def test_markdown_layout_and_units():
    md = table.metrics_table_markdown(RESULTS).splitlines()
    assert len(md) == 4
    header = [c.strip() for c in md[0].strip("|").split("|")]
    assert header[0] == "Method" and len(header) == 13
    assert header[1] == "Appr. GD [cm] ↓" and header[6] == "Appr. Success [ratio] ↑"
    assert header[7] == "Manip. GD [cm] ↓" and header[12] == "Manip. TTR [ratio] ↑"
    gt = [c.strip() for c in md[2].strip("|").split("|")]
    assert gt[:5] == ["GT", "1.20", "5.00", "2.50", "4.00"]  # cm, %, cm^3, mm
    assert gt[6] == "-" and gt[12] == "-"
    ours = [c.strip() for c in md[3].strip("|").split("|")]
    assert ours[6] == "0.800" and ours[12] == "0.900" and ours[7] == "-"


def test_json_values_in_display_units(tmp_path):
    table.write_metrics_table(RESULTS, tmp_path / "t.md", tmp_path / "t.json")
    data = json.loads((tmp_path / "t.json").read_text(encoding="utf-8"))
    assert data["units"]["approach"]["iv"] == "cm³"
    assert data["rows"]["GT"]["approach"]["iv"] == pytest.approx(2.5)
    assert data["rows"]["Ours"]["manipulation"]["gd"] is None
    assert (tmp_path / "t.md").read_text(encoding="utf-8").startswith("| Method")


def test_errors():
    with pytest.raises(ValueError, match="phase 'grasp'"):
        table.metrics_table_markdown({"A": {"grasp": {}}})
    with pytest.raises(ValueError, match=r"metrics \['ttr'\]"):
        table.metrics_table_json({"A": {"approach": {"ttr": 1.0}}})
    with pytest.raises(ValueError, match="non-empty"):
        table.metrics_table_json({})
