"""The ``tfcheck`` command line: argparse subcommands and a dispatch table.

The library raises :class:`~ocp.errors.CaseError` for bad input; only this module turns it into
one line on stderr and exit code 2. Exit codes: 0 success (or "agree"), 1 internal error,
2 bad input, 3 disagreement found.
"""
import argparse
import sys

from ocp.errors import CaseError

EXIT_OK, EXIT_INTERNAL, EXIT_BAD_INPUT, EXIT_DISAGREE = 0, 1, 2, 3


def cmd_validate(args):
    from ocp.case import load_case
    from ocp.io import dumps_json
    out = []
    for ref in args.cases:
        case = load_case(ref)
        out.append(case.to_dict())
    sys.stdout.write(dumps_json(out[0] if len(out) == 1 else out))
    return EXIT_OK


def cmd_cases(args):
    from ocp.case import SHIPPED_DIR, shipped_cases
    for name in shipped_cases():
        print(f"{name}\t{SHIPPED_DIR / (name + '.toml')}")
    return EXIT_OK


COMMANDS = {"validate": cmd_validate, "cases": cmd_cases}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, as for every bad input
        sys.stderr.write(f"tfcheck: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser():
    p = _Parser(prog="tfcheck", description="Terrain-following optimal trajectories, solved two ways and compared.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    v = sub.add_parser("validate", help="check case files and print the normalised problem (JSON)")
    v.add_argument("cases", nargs="+", metavar="CASE", help="a case file, or the name of a shipped case")
    sub.add_parser("cases", help="list the shipped cases")
    return p


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except CaseError as err:
        sys.stderr.write(f"tfcheck: error: {err}\n")
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write("tfcheck: interrupted\n")
        return EXIT_INTERNAL


if __name__ == "__main__":
    raise SystemExit(main())
