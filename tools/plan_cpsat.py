#!/usr/bin/env python3
"""Solve a recell disassembly-planning instance with OR-Tools CP-SAT.

Development-time cross-check of recell-plan's optimiser (CI does not run it).

    cargo run --release -- plan --export bolt.json --runs 1
    pip install ortools
    python3 tools/plan_cpsat.py bolt.json --time-limit 120 --out solution.json

The model is the one documented in crates/recell-plan (src/lib.rs) and the
README, written independently of the Rust code:

* every task gets one agent of a kind that has a mode for it (duration, tool);
* per agent, a circuit over its tasks with a depot node (start zone, no tool):
  consecutive tasks i -> j need start_j >= end_i + travel(zone_i, zone_j)
  + tool_change * [tool_i != tool_j]; the first task needs
  start >= travel(start zone, zone) + tool_change;
* start_j >= end_p for each predecessor p;
* in each zone, a human's task and a robot's task never overlap;
* minimise the makespan.

Times are integers in milliseconds: durations and tool changes are whole
seconds in the bundled data, travel times are rounded *up*, so every CP-SAT
schedule is feasible in the exact (real-valued) model and its makespan can
only be slightly pessimistic.
"""

import argparse
import json
import math
import sys
import time

from ortools.sat.python import cp_model

SCALE = 1000  # ms per s


def ms_up(seconds):
    return int(math.ceil(seconds * SCALE - 1e-6))


def solve(inst, time_limit, workers, seed, hint=None):
    tasks, agents, travel = inst["tasks"], inst["agents"], inst["travel_time_s"]
    n = len(tasks)
    kinds = [a["kind"] for a in agents]
    m = cp_model.CpModel()
    horizon = 0
    for t in tasks:
        durations = [t["modes"][k]["duration_s"] for k in ("human", "robot") if t["modes"][k]]
        horizon += ms_up(max(durations))
    max_travel = max(max(max(row) for row in mat) for mat in travel)
    horizon += n * (ms_up(max_travel) + ms_up(max(a["tool_change_s"] for a in agents)))

    start = [m.NewIntVar(0, horizon, f"s{i}") for i in range(n)]
    end = [m.NewIntVar(0, horizon, f"e{i}") for i in range(n)]
    present = {}  # (task, agent) -> literal
    interval = {}
    for i, t in enumerate(tasks):
        options = []
        for a, ag in enumerate(agents):
            mode = t["modes"][ag["kind"]]
            if mode is None:
                continue
            lit = m.NewBoolVar(f"x{i}_{a}")
            d = ms_up(mode["duration_s"])
            interval[i, a] = m.NewOptionalIntervalVar(start[i], d, end[i], lit, f"iv{i}_{a}")
            present[i, a] = lit
            options.append(lit)
        if not options:
            sys.exit(f"task {t['id']}: no agent can do it")
        m.AddExactlyOne(options)
        for p in t["predecessors"]:
            m.Add(start[i] >= end[p])

    # Sequences with travel and tool changes: one circuit per agent.
    for a, ag in enumerate(agents):
        mine = [i for i in range(n) if (i, a) in present]
        c = ms_up(ag["tool_change_s"])
        arcs = []
        for i in mine:
            zi = tasks[i]["zone"]
            ti = tasks[i]["modes"][ag["kind"]]["tool"]
            first = m.NewBoolVar(f"first{a}_{i}")
            arcs.append((0, i + 1, first))
            m.Add(start[i] >= ms_up(travel[a][ag["start_zone"]][zi]) + c).OnlyEnforceIf(first)
            arcs.append((i + 1, 0, m.NewBoolVar(f"last{a}_{i}")))
            arcs.append((i + 1, i + 1, present[i, a].Not()))
            for j in mine:
                if i == j:
                    continue
                zj = tasks[j]["zone"]
                tj = tasks[j]["modes"][ag["kind"]]["tool"]
                lit = m.NewBoolVar(f"arc{a}_{i}_{j}")
                arcs.append((i + 1, j + 1, lit))
                setup = ms_up(travel[a][zi][zj]) + (c if ti != tj else 0)
                m.Add(start[j] >= end[i] + setup).OnlyEnforceIf(lit)
        arcs.append((0, 0, m.NewBoolVar(f"idle{a}")))
        m.AddCircuit(arcs)

    # Zone exclusion between humans and robots.
    humans = [a for a in range(len(agents)) if kinds[a] == "human"]
    robots = [a for a in range(len(agents)) if kinds[a] == "robot"]
    for z in range(len(inst["zones"])):
        in_zone = [i for i in range(n) if tasks[i]["zone"] == z]
        if len(humans) == 1 and len(robots) == 1:
            # One of each: the zone is a single machine (same-kind tasks cannot overlap anyway).
            ivs = [interval[i, a] for i in in_zone for a in humans + robots if (i, a) in interval]
            if len(ivs) > 1:
                m.AddNoOverlap(ivs)
        else:
            for i in in_zone:
                for j in in_zone:
                    if i == j:
                        continue
                    for h in humans:
                        for r in robots:
                            if (i, h) in interval and (j, r) in interval:
                                m.AddNoOverlap([interval[i, h], interval[j, r]])

    if hint is not None:
        # Warm start from a `recell plan --json` schedule: its agents and starts.
        index = {t["id"]: i for i, t in enumerate(tasks)}
        agent_index = {a["id"]: k for k, a in enumerate(agents)}
        for ag in hint["agents"]:
            a = agent_index[ag["id"]]
            for t in ag["tasks"]:
                i = index[t["task"]]
                m.AddHint(start[i], ms_up(t["start_s"]))
                for (ti, ta), lit in present.items():
                    if ti == i:
                        m.AddHint(lit, 1 if ta == a else 0)

    makespan = m.NewIntVar(0, horizon, "makespan")
    m.AddMaxEquality(makespan, end)
    m.Minimize(makespan)

    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = time_limit
    solver.parameters.num_workers = workers
    solver.parameters.random_seed = seed
    t0 = time.time()
    status = solver.Solve(m)
    wall = time.time() - t0
    if status not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        sys.exit(f"CP-SAT found no schedule: {solver.StatusName(status)}")
    sequences = []
    for a, ag in enumerate(agents):
        mine = [i for i in range(n) if (i, a) in present and solver.Value(present[i, a])]
        mine.sort(key=lambda i: solver.Value(start[i]))
        sequences.append({
            "agent": ag["id"],
            "tasks": [{"task": tasks[i]["id"], "start_s": solver.Value(start[i]) / SCALE,
                       "end_s": solver.Value(end[i]) / SCALE} for i in mine],
        })
    return {
        "solver": f"OR-Tools CP-SAT {cp_model.__dict__.get('__version__', '')}".strip(),
        "status": solver.StatusName(status),
        "makespan_s": solver.Value(makespan) / SCALE,
        "best_bound_s": solver.BestObjectiveBound() / SCALE,
        "wall_time_s": wall,
        "time_limit_s": time_limit,
        "workers": workers,
        "agents": sequences,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("instance", help="JSON written by `recell plan --export`")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="write the solution JSON here")
    ap.add_argument("--hint", help="warm start from the JSON of `recell plan --json`")
    args = ap.parse_args()
    with open(args.instance) as f:
        inst = json.load(f)
    if inst.get("format") != "recell-plan-instance":
        sys.exit(f"{args.instance}: not a recell-plan-instance export")
    try:
        import ortools
        version = ortools.__version__
    except AttributeError:
        version = "unknown"
    hint = None
    if args.hint:
        with open(args.hint) as f:
            hint = json.load(f)
    result = solve(inst, args.time_limit, args.workers, args.seed, hint)
    result["hinted"] = bool(args.hint)
    result["solver"] = f"OR-Tools CP-SAT {version}"
    print(f"{result['status']}: makespan {result['makespan_s']:.3f} s, bound {result['best_bound_s']:.3f} s, "
          f"{result['wall_time_s']:.1f} s wall")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
