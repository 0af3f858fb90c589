"""The certificate (design/certify.py) in words: one line per law, and the paragraph that the
generated header and the integration package's README carry. Kept apart from the certifier so
that codegen reads a design's certificate without importing the analysis (python-control,
scipy)."""
from __future__ import annotations

LAW_NAMES = {"smc": "proposed law (SMC)", "pid": "PID"}


def certificate_line(certificate: dict) -> str:
    """One sentence per law: certified or not, its smallest disk margin and where.

    Parameters
    ----------
    certificate : dict
        design.json's `certificate`.

    Returns
    -------
    str
        E.g. "PID: alpha >= 0.712 at all 5184 corners (certified); ...".
    """
    need, parts = certificate["min_disk_margin"], []
    for law, result in certificate["laws"].items():
        worst, n = result["worst"]["alpha"], len(result["rows"])
        verdict = "certified" if result["certified"] else (
            f"NOT certified: {sum(r[0] < need for r in result['rows'])} corners below {need:g}, "
            f"{result['unstable_corners']} unstable")
        parts.append(f"{LAW_NAMES[law]}: smallest disk margin alpha {worst['value']:.3f} over {n} corners, at "
                     f"{worst['name']} ({verdict})")
    return "; ".join(parts)


def certificate_paragraph(certificate: dict | None) -> str:
    """The certificate in one paragraph, for the generated header and the package README.

    Parameters
    ----------
    certificate : dict or None
        design.json's `certificate`; None for a design built without one.

    Returns
    -------
    str
        Plain text, one paragraph, no line breaks.
    """
    if certificate is None:
        return ("Certificate: none. This design was built without the robustness certificate "
                "(python -m sim design computes it).")
    need = certificate["min_disk_margin"]
    head = ("Certificate: both laws' linearised loops, broken at the plant input, were checked at every corner of "
            f"the spec's declared uncertainty ([uncertainty]) against a symmetric disk margin alpha >= {need:g} "
            "(design/certify.py). ")
    tail = (" BUILT UNCERTIFIED (--allow-uncertified): do not rely on this firmware holding on a stage anywhere in the "
            "declared uncertainty." if certificate["built_uncertified"] else " Certified.")
    return head + certificate_line(certificate) + "." + tail
