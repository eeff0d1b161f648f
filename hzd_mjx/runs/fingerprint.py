"""What must match for a run to resume: the config fingerprint and its key-by-key diff.

A checkpoint stores the fingerprinted part of its run's config (:func:`fingerprinted`) and
its :func:`config_fingerprint`; a resume recomputes both from the run's ``config.json`` and
must get the same. The fingerprinted form is the config as it was laid out when the first
runs were checkpointed, so runs from before a key was added or moved still resume:

* `RESUMABLE_KEYS` may change on ``--resume`` and are left out;
* `ADDED_KEYS_OLD_BEHAVIOUR` are left out at the value that means what the code did before
  the key existed;
* the ``env.randomize`` section (which replaced the switch ``train.domain_randomization``)
  is folded back into that switch while its ranges are today's defaults.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Any

from hzd_mjx.cassie import env as env_lib
from hzd_mjx.cassie import perception
from hzd_mjx.runs.overrides import flatten

#: Keys that may change on --resume (they do not alter what has been computed so far).
RESUMABLE_KEYS = ("train.num_generations", "train.max_wall_time_s", "train.compile_ahead")
#: Keys added after runs were already checkpointed, with the value that means what the
#: code did before the key existed: left out of the fingerprint at that value, so an older
#: run still resumes.
ADDED_KEYS_OLD_BEHAVIOUR = {
    "train.episode_keys": "generation",
    "train.init_params": "",
    "train.strategy": "open_es",
    # Robust training (what a deployment brings): every one off at these values.
    "env.command.switch_rate_hz": 0.0,
    "env.command.ramp_s": 0.0,
    "env.push.duration_range_s": (),
    "env.randomize.actuator_strength_range": (1.0, 1.0),
    # Command shaping in the walking controller: off at 0 on every axis.
    "env.command.max_accel_mps2": (0.0, 0.0),
    # Turning: no yaw-rate command; the keys below act only with one (or are off).
    "env.command.yaw_rate_range_radps": (0.0, 0.0),
    "env.controller.heading_reach_rad": 0.5,
    "env.controller.target_frame_placement": True,
    "env.policy.turning_inputs": False,
    "env.reward.weights.yaw_rate": 0.0,
    "env.reward.yaw_rate_sigma_radps": 0.15,
    "train.tracking_tolerance_radps": 0.05,
    # A constant ES step size; the decay's other two keys act only with it.
    "train.learning_rate_final": 0.0,
    "train.learning_rate_decay_from": 0,
    "train.learning_rate_decay_generations": 1,
    **{
        f"env.observation.{k}": v for k, v in flatten(perception.default_config().to_dict()).items()
    },
}
#: The key the domain-randomisation switch had before the ``env.randomize`` section.
OLD_RANDOMIZE_SWITCH = "train.domain_randomization"


def _plain(config: Mapping[str, Any]) -> dict:
    """A JSON round trip: tuples become lists, so stored and fresh configs compare equal."""
    return json.loads(json.dumps(config, default=str))


def _pop(tree: dict, key: str, unless_not=None, *, always: bool = False) -> None:
    """Remove dotted ``key`` from nested dict ``tree`` if it is absent, ``always``, or
    equal to ``unless_not``; sections left empty by the removal go too."""
    *sections, leaf = key.split(".")
    path = [tree]
    for name in sections:
        node = path[-1].get(name)
        if not isinstance(node, dict):
            return
        path.append(node)
    if leaf in path[-1] and (always or path[-1][leaf] == _plain(unless_not)):
        del path[-1][leaf]
        for parent, name in zip(reversed(path[:-1]), reversed(sections), strict=True):
            if parent[name]:
                break
            del parent[name]


def fingerprinted(cfg_dict: Mapping[str, Any]) -> dict:
    """The part of a resolved config (nested dict) that must match for a resume."""
    out = _plain(cfg_dict)
    for key in RESUMABLE_KEYS:
        _pop(out, key, always=True)
    for key, old in ADDED_KEYS_OLD_BEHAVIOUR.items():
        _pop(out, key, old)
    randomize = out.get("env", {}).get("randomize")
    if randomize is not None:
        default = {"env": {"randomize": _plain(env_lib.default_config().randomize.to_dict())}}
        for key, old in ADDED_KEYS_OLD_BEHAVIOUR.items():
            _pop(default, key, old)
        default = default["env"]["randomize"]
        rest = {k: v for k, v in randomize.items() if k != "enabled"}
        if rest == {k: v for k, v in default.items() if k != "enabled"}:
            out["env"].pop("randomize")
            out.setdefault("train", {})["domain_randomization"] = bool(randomize["enabled"])
    return out


def config_fingerprint(config: Mapping[str, Any]) -> str:
    """16 hex characters of the SHA-256 of the canonical (sorted-key, compact) JSON of a
    JSON-serialisable nested dict."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def config_diff(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """Dotted keys whose values differ between two nested config dicts (or exist in only one).

    Values are compared after a JSON round trip (so tuples equal lists).
    """
    fa, fb = flatten(_plain(a)), flatten(_plain(b))
    return sorted(k for k in fa.keys() | fb.keys() if k not in fa or k not in fb or fa[k] != fb[k])


def describe_diff(stored: Mapping[str, Any], expected: Mapping[str, Any]) -> str:
    """``differing keys: k: checkpoint=.. vs expected=..; ..`` (the first 20)."""
    keys = config_diff(stored, expected)
    if not keys:
        return "configs compare equal key-by-key"
    fs, fe = flatten(_plain(stored)), flatten(_plain(expected))
    missing = "<missing>"
    shown = [
        f"{k}: checkpoint={fs.get(k, missing)!r} vs expected={fe.get(k, missing)!r}" for k in keys
    ]
    more = f" (+{len(shown) - 20} more)" if len(shown) > 20 else ""
    return "differing keys: " + "; ".join(shown[:20]) + more
