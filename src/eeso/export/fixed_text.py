"""The fixed text of ``eeso_controller.c`` for ``precision="fixed"`` (integers only).

The same interface, checks, timing and overrun policy as :data:`eeso.export.templates.SOURCE`,
with ``int32_t`` values in the Q formats of the header, time in integer nanoseconds and
the integer helpers the generated arithmetic calls: :func:`eeso_q` (a 64-bit value times
``2^-s``, rounded to nearest and saturated to 32 bits), :func:`eeso_al` (a 32-bit value
aligned to another format in 64 bits), saturating negation and absolute value, and
``sin``/``cos`` of a turn from a table. No ``float``, no ``double``, no libm.
"""

from __future__ import annotations

import math
import re

from eeso.export.fixed import F_TRIG, TABLE_BITS
from eeso.export.skeleton import c_source

TYPES = """\
#include <stdint.h>

typedef int32_t eeso_real; /* fixed point: value = integer / 2^EESO_Q_... (see below) */
typedef long long eeso_time; /* time [ns] */

#define EESO_SAMPLE_PERIOD {ts} /* Ts [ns]: the observer is discretised for this period */
{formats}
"""

HELPERS = """
/* floor(v / 2^s) for 0 < s < 63, by unsigned shifts only (no shift of a negative value) */
static int64_t eeso_shr(int64_t v, int32_t s)
{{
    int64_t r;
    uint64_t u;
    if (v >= 0) {{
        u = (uint64_t)v;
        u >>= (uint32_t)s;
        r = (int64_t)u;
    }} else {{
        u = (uint64_t)(-(v + 1));
        u >>= (uint32_t)s;
        r = -(int64_t)u - 1;
    }}
    return r;
}}

/* 2^s for 0 <= s < 63 */
static int64_t eeso_bit(int32_t s)
{{
    const uint64_t b = (uint64_t)1U << (uint32_t)s;
    return (int64_t)b;
}}

/* v clamped to the range of int32_t */
static int32_t eeso_sat(int64_t v)
{{
    int32_t r;
    if (v > (int64_t)INT32_MAX) {{
        r = INT32_MAX;
    }} else if (v < (int64_t)INT32_MIN) {{
        r = (int32_t)INT32_MIN;
    }} else {{
        r = (int32_t)v;
    }}
    return r;
}}

/* v * 2^-s rounded to nearest (halves up) and saturated: s > 0 shifts right, s <= 0 left */
static int32_t eeso_q(int64_t v, int32_t s)
{{
    int32_t r;
    if (s > 62) {{
        r = 0;
    }} else if (s > 0) {{
        r = eeso_sat(eeso_shr(v + eeso_bit(s - 1), s));
    }} else if (s > -32) {{
        r = eeso_sat((int64_t)eeso_sat(v) * eeso_bit(-s));
    }} else {{
        r = eeso_sat((v > 0) ? (int64_t)INT32_MAX : ((v < 0) ? (int64_t)INT32_MIN : 0));
    }}
    return r;
}}

/* v * 2^k in 64 bits: exact for 0 <= k < 32, rounded to nearest for k < 0 */
static int64_t eeso_al(int32_t v, int32_t k)
{{
    int64_t r;
    if (k >= 0) {{
        r = (int64_t)v * eeso_bit(k);
    }} else if (k > -63) {{
        r = eeso_shr((int64_t)v + eeso_bit(-k - 1), -k);
    }} else {{
        r = 0;
    }}
    return r;
}}

static int32_t eeso_neg(int32_t a) {{ return (a == INT32_MIN) ? INT32_MAX : -a; }}

static int32_t eeso_abs(int32_t a) {{ return (a < 0) ? eeso_neg(a) : a; }}

static int32_t eeso_min(int32_t a, int32_t b) {{ return (a < b) ? a : b; }}

static int32_t eeso_max(int32_t a, int32_t b) {{ return (a > b) ? a : b; }}

static int32_t eeso_sign(int32_t a)
{{
    return (a > 0) ? EESO_ONE : ((a < 0) ? -EESO_ONE : 0);
}}

/* the angle a (Q f, s = f + 1) in turns: 2^32 is one turn, so the wrap of uint32_t (a
 * conversion modulo 2^32) is the angle modulo 2 pi */
static uint32_t eeso_turns(int32_t a, int32_t s)
{{
    const int64_t turns = eeso_shr(((int64_t)a * EESO_INV_TWO_PI) + eeso_bit(s - 1), s);
    return (uint32_t)turns;
}}

/* sin of the turn u, Q{f_trig}: from the table entry below u, sin(a + h) = sin a + h cos a
 * - h^2 / 2 sin a (error under h^3 / 6 for the step h < 2 pi / {n}) */
static int32_t eeso_sin_turn(uint32_t u)
{{
    const uint32_t i = u >> {idx_shift}U;
    const uint32_t fr = u & {frac_mask}U;
    const int64_t frac = (int64_t)fr;
    const int64_t s = (int64_t)EESO_SIN_TABLE[i];
    const int64_t c = (int64_t)EESO_SIN_TABLE[(i + {quarter}U) & {mask}U];
    const int64_t h = eeso_shr((frac * EESO_TABLE_STEP) + {half_frac}, {idx_bits}); /* Q{f_trig} */
    const int64_t h2 = eeso_shr((h * h) + eeso_bit(30), 31); /* h^2 / 2, Q{f_trig} */
    return eeso_sat((s + eeso_shr((h * c) + eeso_bit(29), 30)) - eeso_shr((h2 * s) + eeso_bit(29), 30));
}}
"""


def helpers(used: set[str]) -> str:
    """The integer helpers the generated ``used`` identifiers call (and those they call)."""
    n = 2**TABLE_BITS
    table = [round(math.sin(2 * math.pi * i / n) * 2**F_TRIG) for i in range(n)]
    rows = [", ".join(str(v) for v in table[i : i + 8]) for i in range(0, n, 8)]
    from eeso.export.fixed import INV_TWO_PI, TABLE_STEP

    head = (
        f"#define EESO_INV_TWO_PI ((int64_t){INV_TWO_PI}) /* 1 / (2 pi) in Q33 */\n"
        f"#define EESO_TABLE_STEP ((int64_t){TABLE_STEP}) /* 2 pi / {n} in Q{F_TRIG} */\n"
        f"/* sin(2 pi i / {n}) in Q{F_TRIG}, i = 0 .. {n - 1} */\n"
        f"static const int32_t EESO_SIN_TABLE[{n}] = {{\n    " + ",\n    ".join(rows) + "\n};\n"
    )
    text = HELPERS.format(
        f_trig=F_TRIG,
        n=n,
        idx_shift=32 - TABLE_BITS,
        frac_mask=hex(2 ** (32 - TABLE_BITS) - 1),
        quarter=n // 4,
        mask=n - 1,
        idx_bits=32 - TABLE_BITS,
        half_frac=2 ** (31 - TABLE_BITS),
    )
    chunks = text.split("\n\n")
    need = set(used)
    for _ in range(3):  # what the helpers call
        need |= {f for c in chunks if _defines(c) in need for f in re.findall(r"eeso_\w+", c)}
    keep = [c for c in chunks if _defines(c) in need]
    one = f"#define EESO_ONE ((int32_t)0x40000000) /* 1.0 in Q{F_TRIG} */\n"
    return (
        (one if "eeso_sign" in need else "")
        + (head if "eeso_sin_turn" in need else "")
        + ("\n" + "\n\n".join(keep) + "\n")
    )


def _defines(chunk: str) -> str | None:
    m = re.search(r"^static \w+ (eeso_\w+)\(", chunk, re.M)
    return m.group(1) if m else None


SOURCE = c_source(
    about="""\
 * Fixed point: integers only (no float, no double, no libm). Every value is an int32_t in
 * the Q format written beside it (value = integer / 2^F), chosen from a run of the
 * scenario with headroom; sums and products go through 64 bits, are rounded to nearest
 * and saturate instead of overflowing. The arithmetic below is printed from the kernels
 * the Python engines run (traced from eeso.sim.loop.sample of the method). No heap, no
 * I/O, no mutable globals.
""",
    includes="#include <limits.h>",
    time_unit="[ns]",
    tolerance="(EESO_SAMPLE_PERIOD / {tol_divisor})",
    sample_index="""\
    eeso_time d;
    eeso_time off;
    if ((c->t0 > 0) && (t < (LLONG_MIN + c->t0))) {{
        return EESO_ERR_TIME_ORDER; /* before sample 0 */
    }}
    if ((c->t0 < 0) && (t > (LLONG_MAX + c->t0))) {{
        return EESO_ERR_TIMING; /* beyond the sample counter */
    }}
    d = t - c->t0;
    if (d < -(EESO_SAMPLE_PERIOD / 2)) {{
        return EESO_ERR_TIME_ORDER; /* before sample 0 */
    }}
    *k = (d + (EESO_SAMPLE_PERIOD / 2)) / EESO_SAMPLE_PERIOD;
    off = d - (*k * EESO_SAMPLE_PERIOD);
    if (off < 0) {{
        off = -off;
    }}
    if (off > EESO_TIME_TOLERANCE) {{
        return EESO_ERR_TIMING;
    }}""",
    formats=", formats as in the header",
    zero="0",
    catch_up="{catch_up}",
    late="(late != 0)",
)


__all__ = ["HELPERS", "SOURCE", "TYPES", "helpers"]
