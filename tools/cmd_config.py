"""``yoyo config``: print every config key with its value in this config and its meaning."""

from __future__ import annotations

from yoyo.config import Config, describe_keys

HELP = "print the effective configuration (every key, value, meaning)"


def add_arguments(p) -> None:
    pass


def run(args, cfg: Config) -> dict:
    flat = {}
    data = cfg.to_dict()
    for key, _default, doc in describe_keys():
        section, name = key.split(".", 1)
        value = data[section][name]
        flat[key] = value
        print(f"{key:<22} {value!s:<14} {doc}")
    print(f"{'(derived) yoyo.r_s':<22} {cfg.yoyo.r_s:<14.6g} fully wound radius [m]")
    print(f"{'(derived) yoyo.theta_b':<22} {cfg.yoyo.theta_b:<14.6g} unwinding angle at full length [rad]")
    return {"config": data, "derived": {"r_s": cfg.yoyo.r_s, "theta_b": cfg.yoyo.theta_b}}
