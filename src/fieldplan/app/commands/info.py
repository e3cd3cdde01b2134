"""``fieldplan info``: links, joints, hulls and collision pairs of a robot."""

from __future__ import annotations

import argparse
from typing import Any

from .common import EXIT_OK, add_robot_options, checker_from
from .output import fmt_vec, print_json


def add_parser(sub, parents: list[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("info", parents=parents, help="links, joints, hulls and collision pairs",
                       description="Print the links, joints (type, axis, limits in rad or m), "
                                   "per-link collision geometry (source, kinds, what the queries "
                                   "check: exact primitives or hulls with their vertex counts, "
                                   "degenerate notes) and the active and skipped collision pairs "
                                   "with reasons.")
    add_robot_options(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    checker = checker_from(args)
    robot = checker.robot
    report = checker.report()
    doc: dict[str, Any] = {
        "robot": robot.name,
        "source": robot.source,
        "root": robot.root,
        "n_dof": robot.n_dof,
        "links": list(robot.link_names),
        "joints": [
            {
                "name": j.name,
                "type": j.type.value,
                "parent": j.parent,
                "child": j.child,
                "axis": list(j.axis),
                "lower": None if j.limit is None else j.limit.lower,
                "upper": None if j.limit is None else j.limit.upper,
                "actuated": j.is_actuated,
                "mimic": None if j.mimic is None else {
                    "joint": j.mimic.joint, "multiplier": j.mimic.multiplier, "offset": j.mimic.offset
                },
            }
            for j in robot.joints
        ],
        "geometry": [
            {
                "link": g.link,
                "source": g.source,
                "kinds": list(g.kinds),
                "hull_vertices": g.n_hull_vertices,
                "checked_as": list(g.checked_as),
                "degenerate": g.degenerate,
                "skipped": list(g.skipped),
            }
            for g in report.links
        ],
        "without_geometry": list(report.without_geometry),
        "active_pairs": [list(p) for p in report.active_pairs],
        "skipped_pairs": [
            {"a": s.a, "b": s.b, "reason": s.reason.value, "detail": s.detail}
            for s in report.skipped_pairs
        ],
    }
    if args.json:
        print_json(doc)
        return EXIT_OK
    print(f"robot {robot.name!r} from {robot.source}")
    print(f"  root link {robot.root!r}, {len(robot.links)} links, {len(robot.joints)} joints, "
          f"{robot.n_dof} actuated (joint order of every q)")
    print(f"links: {', '.join(robot.link_names)}")
    print("joints:")
    for j in doc["joints"]:
        unit = "m" if j["type"] == "prismatic" else "rad"
        if j["type"] == "fixed":
            lim = "-"
        elif j["type"] == "continuous" or j["lower"] is None:
            lim = "unlimited"
        else:
            lim = f"[{j['lower']:.4f}, {j['upper']:.4f}] {unit}"
        extra = "" if j["actuated"] or j["type"] == "fixed" else f" (mimics {j['mimic']['joint']})"
        axis = fmt_vec(j["axis"], 3) if j["type"] != "fixed" else "-"
        print(f"  {j['name']:<22} {j['type']:<10} axis {axis:<22} limits {lim:<26} "
              f"{j['parent']} -> {j['child']}{extra}")
    print("collision geometry (one convex body per link: the hull of what it is checked as):")
    for g in doc["geometry"]:
        kinds = ", ".join(g["kinds"]) or "-"
        notes = [g["degenerate"]] if g["degenerate"] else []
        notes += [f"skipped {s}" for s in g["skipped"]]
        checked = ("checked as " + " + ".join(g["checked_as"]) if g["source"] != "none"
                   else "no geometry (not checked)")
        print(f"  {g['link']:<22} {g['source']:<9} {kinds:<28} {checked}"
              + (f"  [{'; '.join(notes)}]" if notes else ""))
    print(f"active collision pairs ({len(doc['active_pairs'])}):")
    for a, b in doc["active_pairs"]:
        print(f"  {a} - {b}")
    print(f"skipped collision pairs ({len(doc['skipped_pairs'])}):")
    for s in doc["skipped_pairs"]:
        detail = f": {s['detail']}" if s["detail"] else ""
        print(f"  {s['a']} - {s['b']}  ({s['reason']}{detail})")
    if doc["without_geometry"]:
        print(f"links without collision geometry: {', '.join(doc['without_geometry'])}")
    return EXIT_OK
