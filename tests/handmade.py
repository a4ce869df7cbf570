"""Hand-made genomes whose gaits follow from docs/model.md §5, for episode tests."""

from fgrn_warp.fgrn import genome as G

SIGNAL = tuple(G.PRE_EVOLVED_WINDOWS[1])  # an environmental protein with 146 pale pixels
NEAR_SIGNAL = SIGNAL[:2] + (SIGNAL[2] * 1.01,)  # almost the same window: D > 0 against SIGNAL
BLACK = (-0.1, 0.0, 0.05)  # a window inside the Mandelbrot set: every pixel black


def rotate_where(input_index: int, direction: int = -1, ct: float = 0.0) -> G.Genome:
    """Cells whose input `input_index` is 1 rotate every decision (left for direction -1,
    right for +1); the other cells stop, under any FGRN rules (docs/model.md, Options).

    The environmental gene of rank `input_index` carries SIGNAL (lower ranks carry black
    proteins), a receptor admits it, and one behavioural gene reads it with CT = `ct`:
    - left: promoter SIGNAL, AT = -1e9, so it always binds, s = -1, o = -(C̄ - CT) = -200;
    - right: promoter NEAR_SIGNAL, AT = 0.5, binds when D > 0.5, s = +1, o = C̄ - CT.
    Where the signal is absent the cytoplasm is black and C̄ = 0, so with CT = 0 the
    output is exactly 0 (a stop at any θ). With CT > 0 the gate matters there: o stays 0
    with the gate on, and is ∓CT with it off (a turn at θ < CT/200)."""
    n_env = input_index + 1
    types = [G.ENVIRONMENTAL] * n_env + [G.RECEPTOR, G.BEHAVIOURAL]
    coding = [BLACK] * input_index + [SIGNAL, SIGNAL, BLACK]
    promoter = [BLACK] * (n_env + 1) + [SIGNAL if direction < 0 else NEAR_SIGNAL]
    affinity = [0.0] * (n_env + 1) + [-1e9 if direction < 0 else 0.5]
    threshold = [0.0] * (n_env + 1) + [ct]
    return G.Genome(types, promoter, coding, affinity, threshold)
