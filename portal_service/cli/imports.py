"""``portal import``: a problem written for another planner, converted into a problem folder."""

from __future__ import annotations

from pathlib import Path

from portal_service.cli.arguments import EXIT_OK, Parser, positive_int


def cmd_import_contingent(args) -> int:
    from portal_service.scenarios.contingent import convert

    conversion = convert(args.domain, args.problem, max_candidates=args.max_candidates,
                         max_repeated_effects=args.max_repeated_effects)
    out = conversion.write(args.out)
    print(f"wrote {out}/domain.pddl, problem.pddl, uncertainty.toml")
    print("entities " + ", ".join(f"{e.name} ({e.candidates} candidates)" for e in conversion.entities))
    for entity in conversion.entities:
        if entity.merged_by:
            print(f"merged   {entity.name}: {entity.merged_by}")
    print(f"possible worlds {conversion.worlds}")
    print(f"sensing actions {', '.join(conversion.sensing_actions) or 'none'}")
    print(f"check it with: portal check {out}")
    return EXIT_OK


def add_import(sub) -> None:
    from portal_service.scenarios.contingent import MAX_CANDIDATES, MAX_REPEATED_EFFECTS

    p = sub.add_parser("import", help="convert a problem written for another planner into a problem folder")
    formats = p.add_subparsers(dest="format", required=True, parser_class=Parser)
    c = formats.add_parser("contingent", help="contingent-planning PDDL (CLG, K-replanner, SDR, CPOR): oneof, "
                                             "or and unknown in :init, :observe in actions")
    c.add_argument("domain", type=Path, help="the contingent domain file")
    c.add_argument("problem", type=Path, help="the contingent problem file")
    c.add_argument("--out", required=True, type=Path, help="folder to write (domain.pddl, problem.pddl, "
                                                           "uncertainty.toml)")
    c.add_argument("--max-candidates", type=positive_int, default=MAX_CANDIDATES,
                   help=f"refuse an entity of more candidates than this (default {MAX_CANDIDATES})")
    c.add_argument("--max-repeated-effects", type=positive_int, default=MAX_REPEATED_EFFECTS,
                   help="refuse a problem in which one ground action gets more conditional effects than this "
                        f"once its effects on hidden facts are repeated per candidate (default {MAX_REPEATED_EFFECTS})")
    c.set_defaults(func=cmd_import_contingent)
