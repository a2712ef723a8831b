"""One evaluation video of a twin episode with the progress HUD (:func:`pace_twin.render.render_episode`).

The cell renders in its worker (which owns its GL context) into its scratch folder; the MP4, its contact
sheet PNG and its JSON manifest travel back to the parent as the cell's artifacts, under ``video/``.
"""

from __future__ import annotations

from pathlib import Path

from pace_twin.bench._common import load_data
from pace_twin.bench.cells import Cell, CellRun
from pace_twin.bench.report import Report

__all__ = ["plan", "run_cell", "aggregate"]


def plan(config) -> list[Cell]:
    v = dict(config.video)
    return [Cell(config.name, "video", "pace_twin.bench.video:run_cell",
                 {**v, "data": config.data, "data_key": config.data_key}, None, f"{v['policy']}-seed{v['seed']}")]


def run_cell(cell: Cell, scratch: Path) -> dict:
    from pace_twin.render import render_episode

    p = cell.params
    name = f"{p['policy']}_seed{p['seed']}"
    out = scratch / "video" / f"{name}.mp4"
    out.parent.mkdir(parents=True)
    kwargs = {"dataset": load_data(p["data"])} if p["data"] else {}
    result = render_episode(p["policy"], int(p["seed"]), out, camera=p["camera"], fps=float(p["fps"]),
                            size=tuple(p["size"]), seconds=p["seconds"], progress=False, split="test", **kwargs)
    return {"video": f"video/{out.name}",
            "contact_sheet": f"video/{Path(result.contact_sheet).name}" if result.contact_sheet else None,
            "frames": result.frames, "fps": result.fps, "size": list(result.size), "codec": result.codec,
            "backend": result.backend, "camera": result.camera, "sim_seconds": result.sim_seconds,
            "wall_seconds": result.wall_seconds, "policy": p["policy"], "seed": p["seed"]}


def aggregate(config, run: CellRun, report: Report) -> dict:
    cells = run.of_kind("video")
    report.section("Evaluation video")
    if not cells:
        report.text("No video (its cell failed; see Failures).")
        return {}
    v = cells[0]["result"]
    report.text(f"[{v['video']}]({v['video']}): policy `{v['policy']}`, seed {v['seed']}, camera `{v['camera']}`, "
                f"{v['frames']} frames at {v['fps']:g} fps ({v['sim_seconds']:.1f} s of simulated time, "
                f"{v['size'][0]}x{v['size'][1]}, {v['codec']}, {v['backend']}; rendered in "
                f"{v['wall_seconds']:.1f} s). The HUD shows the current human action, the estimated beside the "
                f"true phase, the predicted completion time, the robot's state and last decision, and the "
                f"running waits.")
    if v.get("contact_sheet"):
        report.text(f"![contact sheet of the video]({v['contact_sheet']})")
    return v
