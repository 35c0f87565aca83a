"""Type stubs of the native module driftlab._driftlab (built from python/src/*.rs).

Each function takes the float64 C-contiguous (axes × samples) array prepared by
driftlab._input.as_rows and returns one dict per axis; the public functions of
``driftlab`` wrap these dicts in result objects. Units as documented there.
"""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class DriftlabError(ValueError):
    """Invalid input or parameters; the message locates the problem."""

Rows = npt.NDArray[np.float64]
Result = Dict[str, Any]

def allan(x: Rows, two_d: bool, rate_hz: float, grid: str, taus_s: Optional[List[float]],
          alpha: float, compat: bool) -> List[Result]: ...
def wavelet_variance(x: Rows, two_d: bool, rate_hz: float, robust: bool, efficiency: float,
                     levels: Optional[int], convention: str, alpha: float,
                     compat: bool) -> List[Result]: ...
def contamination_test(x: Rows, two_d: bool, rate_hz: float, efficiency: float,
                       tolerance: float, levels: Optional[int], convention: str, alpha: float,
                       compat: bool) -> List[Result]: ...
def acf_gauss_markov(x: Rows, two_d: bool, rate_hz: float, confidence: float) -> List[Result]: ...
def gmwm(wvs: List[Result], model: str, rate_hz: float, starts: int, seed: int,
         ci_level: float) -> List[Result]: ...
def select(wvs: List[Result], preset: Optional[str], models: Optional[List[str]],
           rate_hz: float, covariance: str, rule_alpha: Optional[float], starts: int, seed: int,
           ci_level: float) -> List[Result]: ...
def simulate(terms: Sequence[Tuple[str, Sequence[float]]], n: int, rate_hz: float,
             seed: int) -> npt.NDArray[np.float64]: ...
def calibrate_six_position(windows: List[Rows], orientations: List[Any], gravity_m_s2: float,
                           method: str) -> Result: ...
def calibrate_rate_table(windows: List[Rows], rates_rad_s: List[float], orientations: List[Any],
                         latitude_rad: Optional[float], method: str) -> Result: ...
def allan_deviation(data: npt.NDArray[np.float64], rate: float, data_type: str, grid: str,
                    taus: Optional[List[float]], overlapping: bool
                    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64],
                               npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
