"""The experiments' figure: mean cumulative regret with 95% bands beside the bounds, and the
share of optimal pulls over time.

Colours are fixed by strategy family (preset or strategy name), whatever subset runs; the
members of a family (a sweep, or a preset beside its variants) are shades of its colour. The
bounds always lie within the regret axes: on a linear scale, when the UCB1 bound dwarfs the
curves, a second panel zooms on the curves (and the Lai-Robbins curve).
"""
from __future__ import annotations

import numpy as np

from rl_core.files import atomic_file
from rl_experiments.bandit_outputs import optimal_share

# One colour per family (matplotlib's tab10 palette); a strategy and its preset share one.
COLOURS = {
    'greedy': '#7f7f7f',
    'epsilon_greedy': '#1f77b4',
    'epsilon_decay': '#17becf',
    'optimistic': '#bcbd22',
    'optimistic_greedy': '#bcbd22',
    'ucb_hoeffding': '#9467bd',
    'ucb1': '#d62728',
    'thompson': '#2ca02c',
    'constant_step': '#ff7f0e',
}
FALLBACK_COLOUR = '#8c564b'
# Above this ratio of the UCB1 bound to the curves' top, a linear plot gets a zoom panel.
ZOOM_RATIO = 2.5


def shade(colour: str, amount: float) -> tuple[float, float, float]:
    """``colour`` mixed with white (amount > 0) or black (amount < 0), |amount| <= 1."""
    from matplotlib.colors import to_rgb
    rgb = np.array(to_rgb(colour))
    rgb = rgb + amount * (1.0 - rgb) if amount >= 0 else rgb * (1.0 + amount)
    return tuple(float(v) for v in rgb)


def colours_for(specs) -> dict:
    """label -> colour for ``specs`` (StrategySpec): the family's colour for a family's only
    member or for the family's unchanged preset, shades of it for the variants."""
    out = {}
    families: dict[str, list] = {}
    for spec in specs:
        families.setdefault(spec.family, []).append(spec)
    for family, members in families.items():
        base = COLOURS.get(family, FALLBACK_COLOUR)
        plain = [s for s in members if not s.changed]
        variants = [s for s in members if s.changed]
        for s in plain:
            out[s.label] = shade(base, 0.0)
        if plain:   # the preset keeps the colour; its variants get lighter shades
            amounts = np.linspace(0.3, 0.65, len(variants)) if len(variants) > 1 else [0.45]
        else:
            amounts = np.linspace(-0.45, 0.45, len(variants)) if len(variants) > 1 else [0.0]
        for s, amount in zip(variants, amounts):
            out[s.label] = shade(base, float(amount))
    return out


def regret_figure(results: dict, specs, bounds_at, title: str, window: int,
                  log_t: bool = False, log_regret: bool = False):
    """The figure (not saved). ``results``: label -> BanditRuns; ``bounds_at(t)`` gives the
    Lai-Robbins and UCB1 bounds at the pulls t (NaN where they do not apply). Axes carry the
    labels ``regret``, ``zoom`` (when drawn) and ``optimal``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    colours = colours_for(specs)
    horizon = len(next(iter(results.values())).regret_sum)
    t_all = np.arange(1, horizon + 1)
    # Plot about 1,000 points: evenly spaced in t, or in log t.
    if log_t:
        idx = np.unique(np.geomspace(1, horizon, min(1000, horizon)).round().astype(int)) - 1
    else:
        idx = np.arange(0, horizon, max(1, horizon // 1000))
    t = t_all[idx]
    lr, auer = bounds_at(t)
    curves_top, curves_low = 0.0, np.inf
    for r in results.values():
        mean, se = r.mean_regret()[idx], r.standard_error()[idx]
        curves_top = max(curves_top, float(np.max(mean + 1.96 * se)))
        positive = mean[mean > 0]
        if positive.size:
            curves_low = min(curves_low, float(positive.min()))
    bound_top = max([float(np.max(b)) for b in (lr, auer) if np.all(np.isfinite(b))],
                    default=0.0)
    zoom = not log_regret and np.all(np.isfinite(auer)) and bound_top > ZOOM_RATIO * curves_top
    fig, axes = plt.subplots(1, 3 if zoom else 2, figsize=(17 if zoom else 12, 4.6), dpi=90)
    ax_r, ax_o = axes[0], axes[-1]
    ax_z = axes[1] if zoom else None
    ax_r.set_label('regret')
    ax_o.set_label('optimal')
    for label, r in results.items():
        mean, se = r.mean_regret()[idx], r.standard_error()[idx]
        colour = colours[label]
        for ax in (ax_r, ax_z) if zoom else (ax_r,):
            ax.plot(t, mean, color=colour, lw=1.4, label=label)
            ax.fill_between(t, mean - 1.96 * se, mean + 1.96 * se, color=colour, alpha=0.25,
                            lw=0)
        ax_o.plot(t, 100 * optimal_share(r, window)[idx], color=colour, lw=1.2, label=label)
    lr_top = float(np.max(lr)) if np.all(np.isfinite(lr)) else 0.0
    if np.all(np.isfinite(lr)):
        for ax in (ax_r, ax_z) if zoom else (ax_r,):
            ax.plot(t, lr, 'k--', lw=1.2, label='Lai-Robbins (asymptotic lower bound)')
    if np.all(np.isfinite(auer)):
        ax_r.plot(t, auer, 'k:', lw=1.4, label=f'UCB1 bound, Auer et al. 2002 '
                                                 f'({auer[-1]:.0f} at T)')
    top = 1.08 * max(curves_top, bound_top, 1e-9)
    if log_regret:
        ax_r.set_yscale('log')
        ax_r.set_ylim(0.8 * min(curves_low, top / 1.08), top * 1.5)
    else:
        ax_r.set_ylim(0, top)
    for ax in (ax_r, ax_z, ax_o):
        if ax is None:
            continue
        if log_t:
            ax.set_xscale('log')
            ax.set_xlim(1, horizon)
        else:
            ax.set_xlim(0, horizon)
        ax.set_xlabel('pull t' + (' (log scale)' if log_t else ''))
    ax_r.set_ylabel('mean cumulative regret (95% band)' + (', log scale' if log_regret else ''))
    if zoom:   # the strategies' legend beside their curves, the bounds' one in the full view
        bound_lines = [h for h in ax_r.get_lines() if h.get_label() not in results]
        ax_r.legend(handles=bound_lines, fontsize=7, loc='upper left')
        ax_z.legend(fontsize=7, loc='upper left')
        ax_z.set_label('zoom')
        ax_z.set_ylim(0, 1.1 * max(curves_top, lr_top))
        ax_z.set_ylabel('mean cumulative regret (95% band)')
        ax_z.set_title('zoom: the curves below the UCB1 bound', fontsize=8)
    else:
        ax_r.legend(fontsize=7, loc='best')
    ax_o.set_ylabel(f'optimal pulls, % of runs (window {window})')
    ax_o.set_ylim(0, 100)
    ax_o.legend(fontsize=7, loc='lower right')
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def save_figure(fig, path: str) -> None:
    """Saves ``fig`` as PNG atomically and closes it."""
    import matplotlib.pyplot as plt

    with atomic_file(path, 'wb') as f:
        fig.savefig(f, format='png')
    plt.close(fig)
