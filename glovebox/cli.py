"""`glovebox`: the one command, with a sub-command per job."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from planner.errors import GloveboxError


def _plan(args) -> int:
    from planner.model import load_robot
    from planner.nlp import Options
    from planner.plan import Planner
    from planner.report import plan_document, table, write
    from planner.scene import load_scene

    scene = load_scene(args.scene)
    robot = load_robot(scene.robot)
    planner = Planner(robot, scene, Options(solver=args.solver, balance=args.balance, torque_limits=not args.no_torque_limits))
    doc = plan_document(planner, planner.plan())
    write(doc, Path(args.out))
    print(table(doc))
    print(f"wrote {Path(args.out) / 'plan.json'} and configurations.png, zmp.png, forces.png")
    if not doc["feasible"]:
        print("plan is NOT feasible: at least one waypoint failed; see the reasons above", file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="glovebox", description="Contact-implicit glovebox supervisor")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("plan", help="plan the scene's path and write plan.json and the paper's figures")
    p.add_argument("--scene", default="paper", help="scene name in assets/scenes, or a .toml path")
    p.add_argument("--solver", choices=("sqp", "ipopt"), default="sqp")
    p.add_argument("--balance", choices=("none", "uniform"), default="none")
    p.add_argument("--no-torque-limits", action="store_true", help="drop the joint-torque constraints")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(run=_plan)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except GloveboxError as exc:
        print(f"glovebox {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
