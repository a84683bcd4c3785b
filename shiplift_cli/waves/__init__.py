"""Ocean-wave stage (paper III-E1, eq. 38-41): spectra, synthesis of deck motion, statistics."""

from ._spectra import (
    NORMALIZE,
    SPECTRA,
    SeaState,
    gamma_dnv,
    jonswap,
    jonswap_numeric_factor,
    pierson_moskowitz,
    spectral_moment,
)
from ._stats import WaveStats, wave_stats
from ._synthesis import (
    AMPLITUDES,
    DOF_NAMES,
    SPACING,
    DeckMotion,
    G,
    WaveComponents,
    discretize,
    raft_rao,
    synthesize,
    synthesize_at,
)

__all__ = [
    "NORMALIZE", "SPECTRA", "SeaState", "gamma_dnv", "jonswap", "jonswap_numeric_factor",
    "pierson_moskowitz", "spectral_moment", "WaveStats", "wave_stats", "AMPLITUDES", "DOF_NAMES",
    "G", "SPACING", "DeckMotion", "WaveComponents", "discretize", "raft_rao", "synthesize",
    "synthesize_at",
]
