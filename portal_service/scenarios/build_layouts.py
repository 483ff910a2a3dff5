"""Write the built-in scenarios' ``problem.pddl`` and ``scenario.toml`` from their layouts.

The written files are the shipped data; this script is how they were made, kept so a layout can
be changed in one place: ``python -m portal_service.scenarios.build_layouts``.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent

OBSERVE_ITEMS = '''
# sense ?c reveals which of these atoms hold after it: the items in cell ?c (?x ranges over items).
[[observe]]
action = "sense"
reveals = ["(at ?x ?c)"]
'''

OBSERVE_ITEMS_PEOPLE = '''
# sense ?c reveals which of these atoms hold after it: the items and people in cell ?c.
[[observe]]
action = "sense"
reveals = ["(at ?x ?c)", "(person-at ?x ?c)"]
'''


def _problem(domain: str, name: str, objects: dict[str, list[str]], init: list[str], goal: list[str]) -> str:
    objs = "\n".join(f"    {' '.join(names)} - {typ}" for typ, names in objects.items())
    inits = "\n".join(f"    {fact}" for fact in init)
    goals = "\n".join(f"      {fact}" for fact in goal)
    return (f"(define (problem {name})\n  (:domain {domain})\n  (:objects\n{objs})\n"
            f"  (:init\n{inits})\n  (:goal (and\n{goals})))\n")


def _edges(pairs: list[tuple[str, str]]) -> list[str]:
    out = []
    for a, b in pairs:
        out += [f"(connected {a} {b})", f"(connected {b} {a})"]
    return out


def _cells_toml(coords: dict[str, tuple[float, float]]) -> str:
    lines = ["", "# Cell coordinates, for plots of the robot's position.", "[cells]"]
    lines += [f"{c} = [{x:.1f}, {y:.1f}]" for c, (x, y) in coords.items()]
    return "\n".join(lines) + "\n"


def _entity_toml(name: str, template: str, pool: list[str]) -> str:
    pool_text = ", ".join(f'"{c}"' for c in pool)
    return f'\n[[entity]]\nname = "{name}"\ntemplate = "{template}"\npool = [{pool_text}]\n'


def _shaping_toml(subgoals: list[str]) -> str:
    goals = ", ".join(f'"{g}"' for g in subgoals)
    return ('\n# POMCP reward shaping (the paper\'s): +1 per subgoal reached, +1 per entity found, '
            '+0.1 per sense.\n'
            f'[shaping]\nsubgoals = [{goals}]\n'
            'subgoal_reward = 1.0\nfound_reward = 1.0\nsense_reward = 0.1\nsense_actions = ["sense"]\n')


def office() -> tuple[str, str]:
    """A hallway of 8 cells with four 2x2 rooms off it, three tables in each room."""
    coords: dict[str, tuple[float, float]] = {}
    pairs: list[tuple[str, str]] = []
    hall = [f"h{i}" for i in range(8)]
    for i, h in enumerate(hall):
        coords[h] = (float(i), 0.0)
    pairs += list(zip(hall, hall[1:]))
    tables: list[str] = []
    # (room name, hallway cell it opens on, x offset, direction +1 up / -1 down)
    rooms = [("ra", 1, 1, 1), ("rb", 5, 5, 1), ("rc", 2, 1, -1), ("rd", 6, 5, -1)]
    for room, door, x0, d in rooms:
        cells = {}
        for dx in range(2):
            for dy in range(2):
                c = f"{room}{dx}{dy}"
                cells[(dx, dy)] = c
                coords[c] = (float(x0 + dx), float(d * (1 + dy)))
        pairs += [(cells[(0, 0)], cells[(1, 0)]), (cells[(0, 1)], cells[(1, 1)]),
                  (cells[(0, 0)], cells[(0, 1)]), (cells[(1, 0)], cells[(1, 1)])]
        door_cell = cells[(door - x0, 0)]
        pairs.append((hall[door], door_cell))
        for k, (dx, dy) in enumerate([(0, 1), (1, 1), (1, 0)]):
            t = f"{room}t{k}"
            tables.append(t)
            x, y = coords[cells[(dx, dy)]]
            coords[t] = (x + 0.3, y + 0.3 * d)
            pairs.append((cells[(dx, dy)], t))
    regions = [c for c in coords if c not in tables]
    init = ["(robot-at h0)", "(hand-empty)"] + _edges(pairs)
    problem = _problem("office", "office", {"cell": regions + tables, "item": ["cup", "plate"],
                                             "container": ["box"]},
                       init, ["(in cup box)", "(in plate box)"])
    toml = ('# Built-in scenario "office" (the paper\'s office domain).\n'
            "# The generator (portal_service.scenarios.generator) picks N candidate cells per entity\n"
            "# from its pool and writes uncertainty.toml.\n"
            '[scenario]\ndescription = "Office: put the cup and the plate in the box; all three are '
            'at uncertain tables."\n')
    for item in ("cup", "plate", "box"):
        toml += _entity_toml(item, f"(at {item} ?)", tables)
    toml += OBSERVE_ITEMS
    toml += _shaping_toml(["(in cup box)", "(in plate box)"])
    toml += _cells_toml(coords)
    return problem, toml


def elevator() -> tuple[str, str]:
    """Two floors of 5x4 region cells, six tables each, joined by 10 sequential elevator cells."""
    coords: dict[str, tuple[float, float]] = {}
    pairs: list[tuple[str, str]] = []
    tables: list[str] = []
    regions: list[str] = []
    table_spots = [(0, 3), (2, 3), (4, 3), (4, 0), (2, 0), (4, 2)]
    for f in (1, 2):
        yoff = 0.0 if f == 1 else 16.0
        grid = {}
        for x in range(5):
            for y in range(4):
                c = f"f{f}x{x}y{y}"
                grid[(x, y)] = c
                coords[c] = (float(x), yoff + y)
                regions.append(c)
        for (x, y), c in grid.items():
            if x + 1 < 5:
                pairs.append((c, grid[(x + 1, y)]))
            if y + 1 < 4:
                pairs.append((c, grid[(x, y + 1)]))
        for k, (x, y) in enumerate(table_spots):
            t = f"f{f}t{k}"
            tables.append(t)
            coords[t] = (x + 0.3, yoff + y + 0.3)
            pairs.append((grid[(x, y)], t))
    lift = [f"e{i}" for i in range(10)]
    for i, e in enumerate(lift):
        coords[e] = (-1.0, 4.0 + 1.1 * i)
    pairs += list(zip(lift, lift[1:]))
    pairs += [("f1x0y3", lift[0]), (lift[-1], "f2x0y0")]
    init = ["(robot-at f1x2y1)", "(hand-empty)", "(wants recipient package)",
            "(supervisor staff)"] + _edges(pairs)
    problem = _problem("elevator", "elevator",
                       {"cell": regions + lift + tables, "item": ["package"], "person": ["recipient", "staff"]},
                       init, ["(delivered package recipient)", "(reported staff)"])
    toml = ('# Built-in scenario "elevator" (the paper\'s elevator domain).\n'
            '[scenario]\ndescription = "Elevator: fetch the package, give it to the recipient, then '
            'report to the staff member; all three at uncertain places on two floors."\n')
    toml += _entity_toml("package", "(at package ?)", tables)
    toml += _entity_toml("recipient", "(person-at recipient ?)", regions)
    toml += _entity_toml("staff", "(person-at staff ?)", regions)
    toml += OBSERVE_ITEMS_PEOPLE
    toml += _shaping_toml(["(delivered package recipient)", "(reported staff)"])
    toml += _cells_toml(coords)
    return problem, toml


def teaser() -> tuple[str, str, str]:
    """Figure 1: bring the cup to the kitchen; 20% on the kitchen table, 80% on the far desk.

    The kitchen table is one step off the way to the desk, and the desk is far (9 moves past the
    kitchen), so looking at the kitchen table first is better in expectation.
    """
    way = ["start", "hall", "kitchen"] + [f"corridor{i}" for i in range(1, 9)] + ["office"]
    coords = {c: (float(i), 0.0) for i, c in enumerate(way)}
    coords["ktable"] = (2.0, 1.0)
    coords["desk"] = (float(len(way) - 1), 1.0)
    pairs = list(zip(way, way[1:])) + [("kitchen", "ktable"), ("office", "desk")]
    init = ["(robot-at start)", "(hand-empty)"] + _edges(pairs)
    problem = _problem("office", "teaser", {"cell": way + ["ktable", "desk"], "item": ["cup"]},
                       init, ["(at cup kitchen)"])
    uncertainty = ('# Figure 1 of the paper: where is the cup?\n'
                   '[[entity]]\nname = "cup"\ncandidates = [\n'
                   '  { facts = ["(at cup ktable)"], p = 0.2 },\n'
                   '  { facts = ["(at cup desk)"], p = 0.8 },\n]\n')
    uncertainty += OBSERVE_ITEMS
    uncertainty += _shaping_toml(["(at cup kitchen)"])
    toml = ('# Built-in scenario "teaser" (Figure 1 of the paper); its uncertainty.toml is fixed.\n'
            '[scenario]\ndescription = "Teaser: bring the cup to the kitchen; 20% on the kitchen table '
            'near the way, 80% on the far desk."\n')
    toml += _cells_toml(coords)
    return problem, toml, uncertainty


def main() -> None:
    for name, builder in (("office", office), ("elevator", elevator)):
        problem, toml = builder()
        (HERE / name / "problem.pddl").write_text(problem)
        (HERE / name / "scenario.toml").write_text(toml)
    problem, toml, uncertainty = teaser()
    (HERE / "teaser" / "problem.pddl").write_text(problem)
    (HERE / "teaser" / "scenario.toml").write_text(toml)
    (HERE / "teaser" / "uncertainty.toml").write_text(uncertainty)


if __name__ == "__main__":
    main()
