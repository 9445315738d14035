"""``skcam info``: a model file's card, signature and versions, without building the model."""

import json
import warnings

from ._common import KEY_ENV, add_key, model_file


def add_parser(sub, parents):
    p_info = sub.add_parser("info", help="a model file's card, signature and versions",
                            parents=parents,
                            description="Print a model file's card, signature status and "
                                        "library versions, without building the model.")
    p_info.add_argument("model", metavar="MODEL.skcam", help="a model file")
    add_key(p_info)
    p_info.add_argument("--json", action="store_true", help="print the manifest as JSON")
    return p_info


def _num(value):
    return f"{value:.4g}" if isinstance(value, (int, float)) and not isinstance(
        value, bool) else repr(value)


def run(args, argv):
    from ..persistence import FORMAT_VERSION
    from ..utils import library_versions
    from ..workflow import ModelComparison, camera_model_card

    path, key = model_file(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        info, card = camera_model_card(path, key=key)
    signed_unverified = any("is signed" in str(w.message) for w in caught)
    status = ("signed, verified with the key" if key is not None else
              "signed; not verified (pass --key or set " + KEY_ENV + ")"
              if signed_unverified else "unsigned")
    if args.json:
        print(json.dumps({"signature": status, **info}, indent=1))
        return info
    print(f"File {path}: {info['format']} format version {info['format_version']} "
          f"(this skcam reads {FORMAT_VERSION}); signature: {status}.")
    versions = info.get("versions") if isinstance(info.get("versions"), dict) else {}
    current = library_versions()
    print("Saved with " + ", ".join(
        f"{lib} {v}" + (f" (now {current[lib]})" if lib in current and current[lib] != v
                        else "") for lib, v in versions.items()) + ".")
    if not isinstance(card, dict):
        print(f"No model card: saved by skcam.persistence.save_model, not skcam fit "
              f"(model {info.get('model', {}).get('class')}).")
        return info
    data = card.get("data") if isinstance(card.get("data"), dict) else {}
    print(f"Model {card.get('model')!r}: {card.get('description', '')}; created "
          f"{card.get('created')}.")
    print(f"Data: {data.get('recordings')} recordings, {data.get('minutes')} min at "
          f"{data.get('fs')} Hz, surgeons {data.get('surgeons')}, tasks {data.get('tasks')}; "
          f"{data.get('camera_movements')} camera movements, {data.get('anchors')} anchors "
          f"({data.get('positives')} positive).")
    lab = card.get("labeller") if isinstance(card.get("labeller"), dict) else {}
    print(f"Labelling: horizon {lab.get('horizon')} s, history {lab.get('history')} s, "
          f"movements {lab.get('movements')!r}, groups by {card.get('group_by')!r}.")
    try:
        print("\n" + ModelComparison(**card["scores"]).format(confusion=False) + "\n")
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        print("(the card's scores are unreadable)")
    policy = card.get("policy") if isinstance(card.get("policy"), dict) else {}
    held = policy.get("held_out") if isinstance(policy.get("held_out"), dict) else {}
    print(f"Alarm policy: {_num(policy.get('target_rate'))} false alarms/min asked, "
          f"threshold {_num(policy.get('threshold'))}, fitted on {policy.get('fitted_on')}; "
          f"on held-out folds {_num(held.get('false_alarms_per_minute'))} false alarms/min, "
          f"recall {_num(held.get('recall'))}.")
    print(f"Calibration: {card.get('calibration')}; a tick every {card.get('hop')} samples.")
    return info
