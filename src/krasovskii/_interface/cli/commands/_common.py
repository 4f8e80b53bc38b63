"""Pieces of text and payload shared by the command modules."""

from ...._display import format_matrix
from ..errors import CLIError


def require_channel(system, command: str, quantity: str) -> None:
    """Refuse a system without a channel w -> z (no B2 or no C1): ``quantity`` of it does
    not exist; one line, exit 2."""
    missing = [what for what, size in (("disturbance w (B2)", system.q),
                                       ("output z (C1)", system.m)) if size == 0]
    if missing:
        raise CLIError(f"{command}: the system has no {' and no '.join(missing)}, so there "
                       f"is no channel w -> z and no {quantity}; give them in [system]")


def gain_lines(g) -> str:
    """The lines a closed-loop table ends with: K (pasteable) and where it came from."""
    text = f"\nclosed loop u = K x, K = {format_matrix(g.K)} (from {g.source})"
    if g.gamma is not None:
        text += f"\n  certified gamma of the design: {g.gamma:.6g}"
    return text


def answer(res, g, payload=None):
    """``(payload, text)`` of a command's result ``res``: its JSON object (``payload``, or
    ``res.to_dict()``) and its table, with the closed loop's K added when there is a gain."""
    payload = res.to_dict() if payload is None else payload
    text = str(res)
    if g is not None:
        payload["K"] = g.K.tolist()
        text += gain_lines(g)
    return payload, text


def render_hints(res, payload, text):
    """``(payload, text)`` with the result's hints (computed by the library, ``res.hints``)
    last: the JSON key "hint" moved after the command's own keys, a "note:" line each."""
    hints = tuple(getattr(res, "hints", ()) or ())
    if hints and "hint" in payload:
        payload["hint"] = payload.pop("hint")
    for note in hints:
        text += "\nnote: " + note
    return payload, text


def proof_model(args, sf, g):
    """The exact model ``--prove`` (and root validation) use: the file's literals for the
    open loop, the exact closed loop of those and of the gain's decimals with a gain."""
    if g is None:
        return sf.literals
    from ...._proofs import closed_loop_model
    return closed_loop_model(sf.system, sf.literals, g.K)


def gain_proof_verdict(payload: dict) -> dict:
    """``payload`` with ``proof_verdict`` beside a gain proof's ``proof_message`` (the key
    ``--prove`` promises on every command): ``"proved"`` when the statement (gamma an
    upper bound on the L2 gain, or the supply rate's dissipativity) is proved, else
    ``"undecided"``.  Nothing is renamed; a verdict already there is kept."""
    if "proof_message" in payload and "proof_verdict" not in payload:
        payload["proof_verdict"] = "proved" if payload.get("proved") else "undecided"
    return payload
