"""``yoyo config``: print every config key with its value in this config and its meaning."""

from __future__ import annotations

from yoyo.config import Config, describe_keys

HELP = "print the effective configuration (every key, value, meaning)"


def add_arguments(p) -> None:
    p.add_argument("--markdown", action="store_true",
                   help="print the keys as the markdown table of docs/config.md (defaults, not this config)")


def markdown_table() -> str:
    """The config-key table of docs/config.md, from the dataclasses (the single source)."""
    rows = ["| key | default | meaning |", "|---|---|---|"]
    for key, default, doc in describe_keys():
        rows.append(f"| `{key}` | `{default}` | {doc.replace('|', '/')} |")
    return "\n".join(rows)


def run(args, cfg: Config) -> dict:
    data = cfg.to_dict()
    if args.markdown:
        print(markdown_table())
        return {"config": data}
    for key, _default, doc in describe_keys():
        section, name = key.split(".", 1)
        print(f"{key:<26} {data[section][name]!s:<16} {doc}")
    print(f"{'(derived) yoyo.r_s':<26} {cfg.yoyo.r_s:<16.6g} fully wound radius [m]")
    print(f"{'(derived) yoyo.theta_b':<26} {cfg.yoyo.theta_b:<16.6g} unwinding angle at full length [rad]")
    return {"config": data, "derived": {"r_s": cfg.yoyo.r_s, "theta_b": cfg.yoyo.theta_b}}
