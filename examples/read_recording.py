"""Read a `hybrid plan --rerun` recording back in Python and print its candidates.

    python examples/read_recording.py out/tower-6.rrd [--refined-only]

rerun 0.41 reads recordings with ``rerun.chunk.RrdReader`` (``rerun.dataframe`` is
gone): ``recordings()`` names what the file holds (application id: the problem;
recording id: unique per run), ``stream()`` yields chunks, each one entity's rows
as an Arrow record batch with one column per timeline and per component. The
candidates are the text log ``/search/candidates`` (one row per level-1 end state,
on the ``search`` timeline) and ``/search/refined`` (levels 2/3's verdict on each
candidate they tried).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def read_log(path: str | Path, entity: str) -> list[tuple[int, str, str]]:
    """(search step, level, text) of every row of a text log entity, in step order."""
    from rerun.chunk import RrdReader

    rows: list[tuple[int, str, str]] = []
    for chunk in RrdReader(str(path)).stream():
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        names = batch.schema.names
        steps = batch.column("search").to_pylist() if "search" in names else [0] * batch.num_rows
        texts = batch.column("TextLog:text").to_pylist()
        levels = (batch.column("TextLog:level").to_pylist() if "TextLog:level" in names
                  else [None] * batch.num_rows)
        for s, t, lv in zip(steps, texts, levels):
            rows.append((int(s), (lv or ["INFO"])[0], t[0]))
    rows.sort(key=lambda r: r[0])
    return rows


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording", help="a .rrd file written by hybrid plan --rerun")
    ap.add_argument("--refined-only", action="store_true", help="only levels 2/3's verdicts")
    args = ap.parse_args(argv)
    from rerun.chunk import RrdReader

    rec = RrdReader(args.recording).recordings()[0]
    print(f"application {rec.application_id!r}, recording {rec.recording_id!r}")
    candidates = [] if args.refined_only else read_log(args.recording, "/search/candidates")
    refined = read_log(args.recording, "/search/refined")
    for step, level, text in candidates:
        print(f"  search {step:4d}  {level:5s} {text}")
    print(f"{len(candidates)} candidate lines; levels 2/3 tried {len(refined)}:")
    for step, level, text in refined:
        print(f"  search {step:4d}  {level:5s} {text}")
    return {"application_id": rec.application_id, "recording_id": rec.recording_id,
            "candidates": candidates, "refined": refined}


if __name__ == "__main__":
    main()
