"""The structures of the paper's examples (Fang, Li & Jeary 2003).

Units are SI throughout. Where the paper's printed data are wrong or
missing the choices made here are stated (see ``docs/errata.md``).
"""

from __future__ import annotations

import numpy as np

from ..model.damping import modal_damping, rayleigh_damping
from ..model.identify import identify_masses
from ..model.structure import Structure, shear_building

__all__ = ["six_story", "ucla_math_science", "ucla_masses_from_gains",
           "UCLA_K", "UCLA_PERIODS", "UCLA_G1", "UCLA_R1_SI",
           "SIX_STORY_MASS", "SIX_STORY_STIFFNESS", "SIX_STORY_DAMPING", "PAPER_S0"]

#: Two-sided PSD of the white-noise ground acceleration of Examples 1 and 2
#: (m^2/s^3 per rad/s): the paper's S0, the default of the paper subpackage
#: and of design files (library functions take S0 as a required argument).
PAPER_S0 = 0.0159

#: Floor mass of examples 1 and 2 (kg). The paper's text prints 3.456e3 kg;
#: its Appendix A (m* = 3.456e5, omega_1^2 = 57.2) needs 3.456e5 kg.
SIX_STORY_MASS = 3.456e5
#: Interstory stiffness (N/m): 3.405e5 kN/m.
SIX_STORY_STIFFNESS = 3.405e8
#: Modal damping ratios of modes 1-6.
SIX_STORY_DAMPING = (0.01, 0.015, 0.02, 0.025, 0.03, 0.035)

#: Stiffness matrix of Eq. (53) (N/m; the paper gives it in 1e5 kN/m),
#: row 0 = first floor, row 4 = roof.
UCLA_K = 1e8 * np.array([
    [4.7875, -2.4569, 0.4229, -0.0497, -0.0173],
    [-2.4569, 3.9408, -2.2843, 0.3952, -0.0267],
    [0.4229, -2.2843, 3.7947, -2.2291, 0.3424],
    [-0.0497, 0.3952, -2.2291, 3.5582, -1.6837],
    [-0.0173, -0.0267, 0.3424, -1.6837, 1.3486]])
UCLA_K.flags.writeable = False

#: Periods (s) of the paper's lumped model of the UCLA building (Section 7).
UCLA_PERIODS = (0.6828, 0.2198, 0.1248, 0.0870, 0.0712)


#: The paper's MIMSC displacement gains for the UCLA building, Eq. (54), in
#: kN/m (first floor first).
UCLA_G1 = (422.4, 1328.4, 2108.0, 2707.4, 2927.3)

#: The paper's UCLA design (s_1 = 4.718e3, Eq. 54) was computed in kN, t, s
#: units: its R1 = 0.1 is R1 = 0.1e-3 in SI (u^T M^-1 u in kN^2/t is 1e-3
#: of its value in N^2/kg), giving s_1 in kN/m.
UCLA_R1_SI = 1e-4


def ucla_masses_from_gains(G1=UCLA_G1, period: float = UCLA_PERIODS[0]) -> np.ndarray:
    """The lumped masses (kg) implied by the paper's MIMSC gains of Eq. (54).

    MIMSC's G1 = M phi_1 s_1 / m_1* (Eq. 38) and K phi_1 = omega_1^2 M phi_1
    give phi_1 proportional to K^-1 G1 and m_i = G1_i / (omega_1^2
    (K^-1 G1)_i). With the printed G1 and T_1 = 0.6828 s this yields about
    82, 106, 107, 108, 103 t; they reproduce T_1 and the direction of G1,
    but not the paper's higher periods (0.2114, 0.1210, 0.0840, 0.0684 s
    against 0.2198, 0.1248, 0.0870, 0.0712 s), nor its s_1: the design on
    them gives s_1 = 4.676e3 kN/m against the printed 4.718e3, and G1
    0.9 % below the printed gains throughout.

    Parameters
    ----------
    G1 : (5,) array_like, optional
        Displacement gains (any consistent unit; default the paper's, kN/m).
    period : float, optional
        Fundamental period T_1 (s).

    Returns
    -------
    masses : (5,) ndarray
        Floor masses (kg), first floor first.

    See Also
    --------
    ucla_math_science : the UCLA building, with these masses for ``masses="gains"``.
    modalctl.identify_masses : masses from the stiffness and the periods.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Section 7, Eq. (54): the gains these masses come from.
    """
    G1 = np.asarray(G1, dtype=float)
    x = np.linalg.solve(UCLA_K, G1)
    omega1 = 2 * np.pi / period
    return G1 / (omega1 ** 2 * x)


def six_story(*, damping=SIX_STORY_DAMPING, actuators="floors") -> Structure:
    """The six-story shear building of numerical examples 1 and 2.

    Floor mass 3.456e5 kg, interstory stiffness 3.405e8 N/m (3.405e5 kN/m),
    modal damping 1, 1.5, 2, 2.5, 3, 3.5 % and a control force at every
    floor (D = I).

    Parameters
    ----------
    damping : sequence of float or damping specification, optional
        Modal damping ratios (default the paper's) or a specification.
    actuators : optional
        Actuator layout, as for `shear_building` (default a force per floor).

    Returns
    -------
    Structure

    See Also
    --------
    ucla_math_science : the building of the paper's Section 7.
    modalctl.paper.tables.table1_statistics : Table 1 on this building.
    modalctl.imsc, modalctl.mimsc : the designs of Examples 1 and 2.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Numerical examples 1 and 2 and Appendix A: the six-story building.

    Examples
    --------
    >>> import modalctl
    >>> modalctl.examples.six_story().n
    6
    """
    spec = damping if hasattr(damping, "ratio") else modal_damping(damping)
    return shear_building(SIX_STORY_MASS, SIX_STORY_STIFFNESS, n=6, damping=spec,
                          actuators=actuators, name="six-story building (Fang et al. 2003)")


def ucla_math_science(xi1: float = 0.01, *, masses="periods") -> Structure:
    """The UCLA Math-Science building model of Section 7 (N-S direction).

    K is Eq. (53). The paper's printed masses are a copy of the periods, so
    by default (``masses="periods"``) the lumped masses are identified from
    K and the periods 0.6828, 0.2198, 0.1248, 0.0870, 0.0712 s
    (`identify_masses`; 0.97e5 to 1.17e5 kg per floor). ``masses="gains"``
    uses instead the masses implied by the paper's gains of Eq. (54)
    (`ucla_masses_from_gains`), which reproduce the paper's design but not
    its higher periods. Damping is Rayleigh with ratio `xi1` at
    modes 0 and 1, the paper's modes 1 and 2 (it gives only xi_1; equal
    ratios at the first two modes is the assumption made here). D = I (five
    control forces). The DOFs are named ``"floor 0"`` (first floor) ...
    ``"floor 3"``, ``"roof"``, zero-based like the signal names ``z[0]`` ...
    ``z[4]``.

    Parameters
    ----------
    xi1 : float, optional
        Damping ratio of modes 1 and 2 (default 1 %; the paper uses 1 % and 2 %).
    masses : {"periods", "gains"} or (5,) array_like, optional
        How the masses are found, or the floor masses (kg), first floor first.

    Returns
    -------
    Structure

    See Also
    --------
    six_story : the building of Examples 1 and 2.
    ucla_masses_from_gains : the masses implied by the paper's gains.
    modalctl.identify_masses : the masses from the periods.
    modalctl.paper.tables.table2 : Table 2 on this building.

    References
    ----------
    .. [1] J. Q. Fang, Q. S. Li and A. P. Jeary, "Modified independent modal
       space control of m.d.o.f. systems", Journal of Sound and Vibration
       261 (2003) 421-441.
       Section 7: the UCLA building, its K (Eq. 53) and periods.

    Examples
    --------
    >>> import numpy as np, modalctl
    >>> b = modalctl.examples.ucla_math_science()
    >>> np.round(modalctl.modal_analysis(b).periods, 4)
    array([0.6828, 0.2198, 0.1248, 0.087 , 0.0712])
    """
    if isinstance(masses, str):
        if masses == "periods":
            masses = identify_masses(UCLA_K, UCLA_PERIODS)
        elif masses == "gains":
            masses = ucla_masses_from_gains()
        else:
            raise ValueError(f"masses must be 'periods', 'gains' or an array of "
                             f"5 masses, got {masses!r}")
    masses = np.asarray(masses, dtype=float)
    if masses.shape != (5,):
        raise ValueError(f"masses must be 'periods', 'gains' or an array of 5 "
                         f"floor masses (kg), got shape {masses.shape}")
    return Structure(np.diag(masses), UCLA_K, damping=rayleigh_damping(xi1),
                     dof_names=[f"floor {i}" for i in range(4)] + ["roof"],
                     name=f"UCLA Math-Science building (xi1 = {100 * xi1:g} %)")
