"""benchmarks/contact_sheet.py on one task at 16 px: the sheet's layout, its table, and that
an existing sheet is never overwritten."""

from __future__ import annotations

import json

import cv2
import scripts


def _script():
    return scripts.load("contact_sheet")


def test_sheet_of_one_task_and_no_overwrite(tmp_path, capsys):
    cs = _script()
    args = ["--tasks", "pull_drawer", "--resolution", "16", "--out", str(tmp_path)]
    assert cs.main(args) == 0
    img = cv2.imread(str(tmp_path / "contact_sheet.png"))
    assert img.shape == (24 + 16, cs.LABEL_W + 3 * 16, 3)
    cells = img[24:, cs.LABEL_W :]
    assert cells.std() > 5  # rendered frames, not blank
    rows = json.loads((tmp_path / "contact_sheet.json").read_text())["rows"]
    assert [r["task"] for r in rows] == ["pull_drawer"]
    assert all(rows[0][f"changed_px_{c}"] > 0 for c in ("front", "left", "right"))
    assert cs.main(args) == 2 and "exists" in capsys.readouterr().out
    assert cs.main(["--tasks", "no_such_task", "--out", str(tmp_path / "x")]) == 2
    assert "valid: " in capsys.readouterr().out
