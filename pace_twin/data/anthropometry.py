"""Bodies of the synthetic subjects: anthropometry by sex, handedness, and where the working shoulder is.

Figures (mm, unweighted sample mean and standard deviation) from ANSUR II: Gordon C.C. et al., *2012
Anthropometric Survey of U.S. Army Personnel: Methods and Summary Statistics*, NATICK/TR-15/007, U.S. Army
Natick SRDEC, 2014, computed from its public files ``ANSUR II MALE Public.csv`` (n = 4082) and ``ANSUR II
FEMALE Public.csv`` (n = 1986):

=========================================  ==============  ==============
dimension (ANSUR II variable)              men mean (SD)   women mean (SD)
=========================================  ==============  ==============
stature (``stature``)                      1756.2 (68.6)   1628.5 (64.2)
acromial height (``acromialheight``)       1440.7 (63.3)   1335.1 (58.1)
upper arm (``acromionradialelength``)      335.2 (17.5)    311.2 (17.2)
forearm (``radialestylionlength``)         267.9 (15.4)    241.3 (15.2)
hand length (``handlength``)               193.3 (9.9)     181.1 (10.1)
biacromial breadth (``biacromialbreadth``) 415.7 (19.2)    365.3 (18.3)
=========================================  ==============  ==============

Left-handed share 10.6 %: Papadatou-Pastou M. et al., "Human handedness: A meta-analysis", *Psychological
Bulletin* 146(6), 2020, doi:10.1037/bul0000229 (n = 2,396,170).

Hip (greater trochanter) height 0.530 x stature, the pivot of a forward lean: Drillis R., Contini R.,
Bluestein M., "Body segment parameters: a survey of measurement techniques", *Artificial Limbs* 8, 1964
(segment-length proportions of stature).

Not from a source (choices of this project, stated here): the sexes are equally likely; the dimensions
other than stature correlate with stature by :data:`STATURE_CORRELATION` (ANSUR II publishes the marginals
above; each draw keeps its marginal mean and SD exactly, only the joint structure is assumed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ANSUR_II", "LEFT_HANDED_SHARE", "HIP_HEIGHT_RATIO", "STATURE_CORRELATION", "DIMENSIONS", "Body"]

#: (mean, SD) in metres, per sex, of ANSUR II's public data (see the module docstring).
ANSUR_II: dict[str, dict[str, tuple[float, float]]] = {
    "male": {"stature": (1.7562, 0.0686), "acromial_height": (1.4407, 0.0633), "upper_arm": (0.3352, 0.0175),
             "forearm": (0.2679, 0.0154), "hand_length": (0.1933, 0.0099), "shoulder_breadth": (0.4157, 0.0192)},
    "female": {"stature": (1.6285, 0.0642), "acromial_height": (1.3351, 0.0581), "upper_arm": (0.3112, 0.0172),
               "forearm": (0.2413, 0.0152), "hand_length": (0.1811, 0.0101), "shoulder_breadth": (0.3653, 0.0183)},
}
DIMENSIONS = tuple(ANSUR_II["male"])
#: Papadatou-Pastou et al. 2020, best overall estimate.
LEFT_HANDED_SHARE = 0.106
#: Drillis, Contini & Bluestein 1964: greater trochanter height / stature.
HIP_HEIGHT_RATIO = 0.530
#: Assumed correlation of each dimension with stature (not published with the marginals; a choice).
STATURE_CORRELATION = {"stature": 1.0, "acromial_height": 0.95, "upper_arm": 0.75, "forearm": 0.75,
                       "hand_length": 0.7, "shoulder_breadth": 0.5}


@dataclass(frozen=True)
class Body:
    """One subject's body: sex, handedness and the dimensions (m) the hand's motion depends on."""

    sex: str
    left_handed: bool
    stature: float
    acromial_height: float
    upper_arm: float
    forearm: float
    hand_length: float
    shoulder_breadth: float

    @classmethod
    def draw(cls, rng: np.random.Generator, *, sex: str | None = None) -> "Body":
        """A body from ANSUR II's marginals (normal per dimension, correlated with stature), a sex drawn
        at even odds unless given, and left-handedness at :data:`LEFT_HANDED_SHARE`."""
        drawn_sex = "male" if rng.random() < 0.5 else "female"
        sex = sex or drawn_sex
        if sex not in ANSUR_II:
            raise ValueError(f"Body: sex must be one of {sorted(ANSUR_II)}, got {sex!r}")
        left = bool(rng.random() < LEFT_HANDED_SHARE)
        z = rng.standard_normal(len(DIMENSIONS))
        values = {}
        for k, name in enumerate(DIMENSIONS):
            rho = STATURE_CORRELATION[name]
            zk = z[0] if name == "stature" else rho * z[0] + np.sqrt(1.0 - rho * rho) * z[k]
            mean, sd = ANSUR_II[sex][name]
            values[name] = float(mean + sd * zk)
        return cls(sex=sex, left_handed=left, **values)

    @classmethod
    def given_stature(cls, sex: str, stature: float | None = None, *, left_handed: bool = False) -> "Body":
        """The expected body of a ``sex`` subject of ``stature`` m (None: the sex's mean stature): each
        dimension at its mean conditional on stature under the model :meth:`draw` samples from,
        ``mean + rho * sd * (stature - mean_stature) / sd_stature`` (what a recording's metadata, which
        gives sex, hand and stature, says about the rest of the body)."""
        if sex not in ANSUR_II:
            raise ValueError(f"Body: sex must be one of {sorted(ANSUR_II)}, got {sex!r}")
        mean0, sd0 = ANSUR_II[sex]["stature"]
        stature = mean0 if stature is None else float(stature)
        if not (np.isfinite(stature) and 0.5 < stature < 2.6):
            raise ValueError(f"Body: stature must be a finite height in metres (0.5 to 2.6), got {stature!r}")
        z = (stature - mean0) / sd0
        values = {name: float(mean + STATURE_CORRELATION[name] * sd * z) for name, (mean, sd) in ANSUR_II[sex].items()}
        values["stature"] = stature
        return cls(sex=sex, left_handed=bool(left_handed), **values)

    @property
    def side(self) -> float:
        """+1 for the right hand (+x, the subject faces +y), -1 for the left: the working hand's side."""
        return -1.0 if self.left_handed else 1.0

    @property
    def hip_height(self) -> float:
        return HIP_HEIGHT_RATIO * self.stature

    def shoulder(self, stance: np.ndarray, lean: float) -> np.ndarray:
        """(3,) m: the working shoulder of a person standing at ``stance`` (floor point, facing +y) with the
        trunk pitched forward by ``lean`` rad about the hips."""
        trunk = self.acromial_height - self.hip_height
        return np.asarray(stance, dtype=float) + np.array(
            [self.side * self.shoulder_breadth / 2, trunk * np.sin(lean),
             self.hip_height + trunk * np.cos(lean)])

    def mirrored(self) -> "Body":
        """The same body with the other hand working."""
        from dataclasses import replace

        return replace(self, left_handed=not self.left_handed)
