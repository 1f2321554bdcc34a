#!/usr/bin/env python3
"""The path of a test binary, from cargo's JSON messages on stdin.

    cargo test --workspace --no-run --message-format=json-render-diagnostics \
        | python3 tests/bus/cargo_executable.py nodes

prints the executable of the target named NAME (exit 1, and a line on stderr, if cargo built
no such executable). Diagnostics, rendered by cargo, go to stderr as usual.
"""
import json
import sys


def main():
    if len(sys.argv) != 2:
        sys.exit(f"usage: {sys.argv[0]} TARGET_NAME < cargo-json")
    name = sys.argv[1]
    found = None
    for line in sys.stdin:
        try:
            m = json.loads(line)
        except ValueError:
            continue
        if (m.get("reason") == "compiler-artifact" and m["target"]["name"] == name
                and m.get("executable")):
            found = m["executable"]
    if not found:
        sys.exit(f"cargo built no executable named {name}")
    print(found)


if __name__ == "__main__":
    main()
