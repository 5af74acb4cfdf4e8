"""The library robots: Puma 560, Stanford arm and a 4-DOF SCARA.

Puma 560 and Stanford carry exactly the data of Robotics Toolbox for Python's
``models.DH.Puma560`` and ``models.DH.Stanford`` (P. Corke; Puma: Corke and
Armstrong-Helouvry, "A search for consensus among model parameters reported for the
PUMA 560 robot", ICRA 1994, with the 26.45 inch pedestal in d1; Stanford: Paul 1981,
tables 6.5-6.6).  The SCARA is an Adept (Omron) Cobra s600: its geometry (d1 = 387 mm,
inner link 325 mm, outer link 275 mm, 210 mm J3 stroke) is that of Robotics Toolbox for
Python's ``Cobra600`` model; joint ranges (J1 +-105 deg, J2 +-150 deg, J4 +-360 deg),
payload (5.5 kg max) and robot mass (41 kg) are the figures of the Cobra s600 data
sheet.  The split of the moving mass between the links, the motor data and the friction
are documented estimates (slender-link inertias, 100:1 harmonic drives on J1/J2, a
20 mm-lead ball screw spline on J3).

Every factory takes ``armature=True, friction=True``; ``*_plant`` functions return the
plant :class:`~mbd.system.System` for the catalog, ``*_stiction_plant`` the same plant
whose joints stick (:mod:`~mbd.models.robots.stiction`; catalog variants beside the
Coulomb plants, which stay the default).
"""

from __future__ import annotations

from math import pi

import numpy as np

from mbd.models.robots.arm import RobotArm
from mbd.models.robots.dh import DHLink
from mbd.system import System

__all__ = [
    "puma560",
    "puma560_plant",
    "puma560_stiction_plant",
    "scara",
    "scara_plant",
    "scara_stiction_plant",
    "stanford",
    "stanford_plant",
]

DEG = pi / 180
INCH = 0.0254

#: Named configurations of Robotics Toolbox for Python's Puma560.
PUMA560_CONFIGURATIONS = {
    "qz": np.zeros(6),
    "qr": np.array([0, pi / 2, -pi / 2, 0, 0, 0]),
    "qs": np.array([0, 0, -pi / 2, 0, 0, 0]),
    "qn": np.array([0, pi / 4, -pi, 0, pi / 4, 0]),
}


def puma560(armature: bool = True, friction: bool = True) -> RobotArm:
    """The Unimation Puma 560 (6R, standard DH, pedestal included in ``d1 = 0.67183 m``)."""
    from mbd.models.robots.inverse_geometry import puma560_inverse_geometry

    R = "R"
    links = [
        DHLink(R, d=26.45 * INCH, a=0, alpha=pi / 2, m=0, r=(0, 0, 0), I=(0, 0.35, 0, 0, 0, 0),
               Jm=200e-6, G=-62.6111, B=1.48e-3, Tc=(0.395, -0.435), qlim=(-160 * DEG, 160 * DEG)),
        DHLink(R, d=0, a=0.4318, alpha=0, m=17.4, r=(-0.3638, 0.006, 0.2275),
               I=(0.13, 0.524, 0.539, 0, 0, 0), Jm=200e-6, G=107.815, B=0.817e-3,
               Tc=(0.126, -0.071), qlim=(-45 * DEG, 225 * DEG)),
        DHLink(R, d=0.15005, a=0.0203, alpha=-pi / 2, m=4.8, r=(-0.0203, -0.0141, 0.070),
               I=(0.066, 0.086, 0.0125, 0, 0, 0), Jm=200e-6, G=-53.7063, B=1.38e-3,
               Tc=(0.132, -0.105), qlim=(-225 * DEG, 45 * DEG)),
        DHLink(R, d=0.4318, a=0, alpha=pi / 2, m=0.82, r=(0, 0.019, 0),
               I=(1.8e-3, 1.3e-3, 1.8e-3, 0, 0, 0), Jm=33e-6, G=76.0364, B=71.2e-6,
               Tc=(11.2e-3, -16.9e-3), qlim=(-110 * DEG, 170 * DEG)),
        DHLink(R, d=0, a=0, alpha=-pi / 2, m=0.34, r=(0, 0, 0),
               I=(0.3e-3, 0.4e-3, 0.3e-3, 0, 0, 0), Jm=33e-6, G=71.923, B=82.6e-6,
               Tc=(9.26e-3, -14.5e-3), qlim=(-100 * DEG, 100 * DEG)),
        DHLink(R, d=0, a=0, alpha=0, m=0.09, r=(0, 0, 0.032),
               I=(0.15e-3, 0.15e-3, 0.04e-3, 0, 0, 0), Jm=33e-6, G=76.686, B=36.7e-6,
               Tc=(3.96e-3, -10.5e-3), qlim=(-266 * DEG, 266 * DEG)),
    ]  # fmt: skip
    return RobotArm(
        links,
        "puma560",
        armature=armature,
        friction=friction,
        inverse_geometry=puma560_inverse_geometry,
        payload_max=2.5,
        q_home=PUMA560_CONFIGURATIONS["qn"],  # programs start at the nominal pose
        description="Unimation Puma 560, 6R (Robotics Toolbox for Python data)",
    )


def stanford(armature: bool = True, friction: bool = True) -> RobotArm:
    """The Stanford arm (RRTRRR, standard DH; gear ratios 1, armature as reflected)."""
    from mbd.models.robots.inverse_geometry import stanford_inverse_geometry

    links = [
        DHLink("R", d=0.412, a=0, alpha=-pi / 2, m=9.29, r=(0, 0.0175, -0.1105),
               I=(0.276, 0.255, 0.071, 0, 0, 0), Jm=0.953, G=1, qlim=(-170 * DEG, 170 * DEG)),
        DHLink("R", d=0.154, a=0, alpha=pi / 2, m=5.01, r=(0, -1.054, 0),
               I=(0.108, 0.018, 0.100, 0, 0, 0), Jm=2.193, G=1, qlim=(-170 * DEG, 170 * DEG)),
        DHLink("P", theta=-pi / 2, a=0.0203, alpha=0, m=4.25, r=(0, 0, -6.447),
               I=(2.51, 2.51, 0.006, 0, 0, 0), Jm=0.782, G=1, qlim=(12 * INCH, 50 * INCH)),
        DHLink("R", d=0, a=0, alpha=-pi / 2, m=1.08, r=(0, 0.092, -0.054),
               I=(0.002, 0.001, 0.001, 0, 0, 0), Jm=0.106, G=1, qlim=(-170 * DEG, 170 * DEG)),
        DHLink("R", d=0, a=0, alpha=pi / 2, m=0.630, r=(0, 0.566, 0.003),
               I=(0.003, 0.0004, 0, 0, 0, 0), Jm=0.097, G=1, qlim=(-90 * DEG, 90 * DEG)),
        DHLink("R", d=0, a=0, alpha=0, m=0.51, r=(0, 0, 1.554),
               I=(0.013, 0.013, 0.0003, 0, 0, 0), Jm=0.020, G=1, qlim=(-170 * DEG, 170 * DEG)),
    ]  # fmt: skip
    return RobotArm(
        links,
        "stanford",
        armature=armature,
        friction=friction,
        inverse_geometry=stanford_inverse_geometry,
        payload_max=2.0,
        description="Stanford arm, RRTRRR (Robotics Toolbox for Python data)",
    )


#: SCARA geometry [m] (Adept Cobra s600 data sheet): base height to the J2 plane, links.
SCARA_D1, SCARA_A1, SCARA_A2, SCARA_STROKE = 0.387, 0.325, 0.275, 0.210


def scara(armature: bool = True, friction: bool = True) -> RobotArm:
    """A 4-DOF RRTR SCARA with Adept Cobra s600 geometry (all joint axes vertical, up).

    DH table (the convention of docs/THEORY.md §4.1): ``q1`` and ``q2`` turn the arms in the
    horizontal plane, ``q3`` is the quill's height (``pz = d1 + q3``, range
    ``[-0.210, 0]`` m: zero is the top of the stroke), ``q4`` turns the gripper so that
    its x axis points at ``q1 + q2 + q4``.
    """
    from mbd.models.robots.inverse_geometry import scara_inverse_geometry

    # Estimated mass split of the 41 kg robot: inner arm 7.0 kg, outer arm with the J3/J4
    # motors 5.0 kg, quill (ball screw spline) 1.2 kg, tool flange 0.4 kg.
    m1, m2, m3, m4 = 7.0, 5.0, 1.2, 0.4
    a1, a2 = SCARA_A1, SCARA_A2
    links = [
        DHLink("R", d=SCARA_D1, a=a1, alpha=0, m=m1, r=(-a1 / 2, 0, 0),
               I=(0.02, m1 * a1**2 / 12 + 0.02, m1 * a1**2 / 12 + 0.02), Jm=1.2e-4, G=100,
               B=8e-5, Tc=(0.012, -0.012), qlim=(-105 * DEG, 105 * DEG)),
        DHLink("R", d=0, a=a2, alpha=0, m=m2, r=(-0.12, 0, 0.03),
               I=(0.012, m2 * a2**2 / 12 + 0.012, m2 * a2**2 / 12 + 0.01), Jm=6e-5, G=100,
               B=5e-5, Tc=(0.008, -0.008), qlim=(-150 * DEG, 150 * DEG)),
        DHLink("P", theta=0, a=0, alpha=0, m=m3, r=(0, 0, 0.15),
               I=(m3 * 0.35**2 / 12, m3 * 0.35**2 / 12, 2e-4), Jm=2e-5, G=2 * pi / 0.02,
               B=2e-5, Tc=(0.004, -0.004), qlim=(-SCARA_STROKE, 0)),
        DHLink("R", d=0, a=0, alpha=0, m=m4, r=(0, 0, -0.02),
               I=(2e-4, 2e-4, 1e-4), Jm=2e-5, G=30, B=1e-5, Tc=(0.002, -0.002),
               qlim=(-360 * DEG, 360 * DEG)),
    ]  # fmt: skip
    return RobotArm(
        links,
        "scara",
        armature=armature,
        friction=friction,
        inverse_geometry=scara_inverse_geometry,
        payload_max=5.5,
        description="4-DOF RRTR SCARA, Adept Cobra s600 geometry",
    )


def puma560_plant(armature: bool = True, friction: bool = True) -> System:
    """The Puma 560 plant System (see :meth:`RobotArm.plant`)."""
    return puma560(armature, friction).plant()


def stanford_plant(armature: bool = True, friction: bool = True) -> System:
    """The Stanford arm plant System."""
    return stanford(armature, friction).plant()


def scara_plant(armature: bool = True, friction: bool = True) -> System:
    """The SCARA plant System."""
    return scara(armature, friction).plant()


def scara_stiction_plant(armature: bool = True) -> System:
    """The SCARA plant with stiction in every joint (:mod:`~mbd.models.robots.stiction`)."""
    from mbd.models.robots.stiction import stiction_plant

    return stiction_plant(scara(armature, friction=True))


def puma560_stiction_plant(armature: bool = True) -> System:
    """The Puma 560 plant with stiction in every joint."""
    from mbd.models.robots.stiction import stiction_plant

    return stiction_plant(puma560(armature, friction=True))
