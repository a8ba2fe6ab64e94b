"""Paper materials: published constants, each with its source.

The paper names only thicknesses (0.07, 0.09, 0.26 mm) and qualities (thin: easy to tear,
resists wrinkling; thick: hard to tear, prone to wrinkling). Everything else comes from published
paper data, never from tuning (sources below, gathered in docs/materials.md):

- [Ragauskas] Georgia Tech IPST, "Structural Characteristics of Paper": copy paper 75 g/m² at
  102 µm (0.74 g/cm³), linerboard 205 g/m² at 293 µm (0.70 g/cm³).
- [Ashby] M. F. Ashby, Materials and the Environment, data sheet "Paper and cardboard":
  E 3–8.9 GPa, tensile strength 23–51 MPa, elongation 0.75–2 %, yield strength 15–34 MPa.
- [TSI] isotropic-equivalent tensile stiffness index ≈ 5 kNm/g (geometric mean of MD ≈ 7–9 and
  CD ≈ 3–4 kNm/g for fine paper and kraftliner; Niskanen, Paper Physics), E = TSI · density.
- [Schulgasser] K. Schulgasser, "The in-plane Poisson ratio of paper", Fibre Sci. Technol. 19
  (1983): ν = 1/3 for isotropic sheets.
- [Seth-Page] Seth & Page, "The stress strain curve of paper" (1981): departure from linearity
  at a few tenths of a percent strain, taken here as 0.30 %.
- [T549] TAPPI T549 / ASTM D4917 static friction of paper on paper 0.30–0.45; rubber on
  uncoated paper 0.65–0.90.

Anisotropy: one isotropic value, the geometric mean of machine and cross direction.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "GRAMMAGE_TOLERANCE",
    "MATERIAL_PRESETS",
    "THICKNESS_TOLERANCE",
    "PaperMaterial",
    "resolve_material",
]

# Batch-to-batch spread of a paper within its specification, drawn per episode around the preset
# (EnvConfig.variation, issue 26; docs/notes/2026-12-20-force-physics-sources.md §7):
# grammage ±5 % of nominal ("5 pct tolerance", US GPO paper specification JCP A70; the
# Blossary's "nominal weight");
GRAMMAGE_TOLERANCE = 0.05
# thickness ±0.011–0.013 mm on 60–90 g/m² offset and writing paper (GPO JCP A70 / D10), the
# middle taken. Modulus and strength spread by RandomizationConfig.material_spread (±5 %; the
# tensile-strength CoV within a roll is 3–8 % per test series, from memory).
THICKNESS_TOLERANCE = 0.012e-3  # m


class PaperMaterial(BaseModel):
    """Constants of one paper. SI units throughout."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1)
    thickness: float = Field(gt=0, le=2e-3, description="sheet thickness [m]")
    density: float = Field(gt=100, le=2000, description="bulk density [kg/m³]")
    young: float = Field(gt=1e7, le=5e10, description="in-plane Young's modulus [Pa]")
    poisson: float = Field(ge=0, lt=0.5)
    tensile_strength: float = Field(gt=0, description="tensile strength per width [N/m]")
    strain_at_break: float = Field(gt=0, lt=0.5, description="tensile strain at break [-]")
    yield_strain: float = Field(gt=0, lt=0.1, description="elastic limit (outer-fibre) [-]")
    damping: float = Field(ge=0, le=0.1, description="Rayleigh stiffness damping [s]")
    friction: float = Field(gt=0, le=2, description="paper-on-paper/box sliding friction")
    source: str = ""

    @model_validator(mode="after")
    def _consistent(self) -> PaperMaterial:
        # A tensile strength that the sheet cannot carry before its breaking strain is a typo.
        if self.tensile_strength > 1.5 * self.young * self.thickness * self.strain_at_break:
            raise ValueError(
                f"material '{self.name}': tensile_strength {self.tensile_strength:.0f} N/m exceeds "
                f"1.5 × E·t·strain_at_break = "
                f"{1.5 * self.young * self.thickness * self.strain_at_break:.0f} N/m"
            )
        return self

    @property
    def grammage(self) -> float:
        """Areal density [kg/m²]."""
        return self.density * self.thickness

    @property
    def membrane_stiffness(self) -> float:
        """E·t [N/m]."""
        return self.young * self.thickness

    @property
    def bending_stiffness(self) -> float:
        """D = E t³ / 12(1 − ν²) [N·m]."""
        return self.young * self.thickness**3 / (12.0 * (1.0 - self.poisson**2))


_COMMON = "density [Ragauskas]; E = 5 kNm/g × density [TSI, Ashby]; ν [Schulgasser]; "

MATERIAL_PRESETS: dict[str, PaperMaterial] = {
    # Light gift-wrap / text paper: 0.07 mm at 780 kg/m³ = 55 g/m².
    "thin": PaperMaterial(
        name="thin",
        thickness=0.07e-3,
        density=780.0,
        young=4.0e9,
        poisson=0.30,
        tensile_strength=2.2e3,  # 31 MPa × 0.07 mm, inside Ashby's 23–51 MPa
        strain_at_break=0.018,  # Ashby 0.75–2 % (MD-dominated)
        yield_strain=0.003,  # [Seth-Page], Ashby σ_y/E ≈ 0.4 %
        damping=0.002,  # s; structural loss ≈ 0.03 at the sheet's low modes (unverified)
        friction=0.45,  # [T549]
        source=_COMMON + "strength 31 MPa [Ashby]",
    ),
    # Standard wrapping/printing paper: 0.09 mm at 780 kg/m³ = 70 g/m².
    "medium": PaperMaterial(
        name="medium",
        thickness=0.09e-3,
        density=780.0,
        young=4.0e9,
        poisson=0.30,
        tensile_strength=2.8e3,  # 31 MPa × 0.09 mm; 80 g/m² copy paper GM of 4 MD / 2 CD kN/m
        strain_at_break=0.022,
        yield_strain=0.003,
        damping=0.002,
        friction=0.45,
        source=_COMMON + "strength 31 MPa [Ashby]",
    ),
    # Kraft / linerboard-like paper: 0.26 mm at 700 kg/m³ = 180 g/m².
    "thick": PaperMaterial(
        name="thick",
        thickness=0.26e-3,
        density=700.0,
        young=3.5e9,
        poisson=0.30,
        tensile_strength=9.0e3,  # 35 MPa × 0.26 mm; kraftliner GM of ≈13 MD / 6 CD kN/m
        strain_at_break=0.028,
        yield_strain=0.003,
        damping=0.002,
        friction=0.45,
        source=_COMMON + "linerboard density [Ragauskas], strength 35 MPa [Ashby]",
    ),
}


def resolve_material(material: str | PaperMaterial) -> PaperMaterial:
    """A preset by name, or a user-defined material as given."""
    if isinstance(material, PaperMaterial):
        return material
    try:
        return MATERIAL_PRESETS[material]
    except KeyError:
        raise ValueError(
            f"unknown paper material '{material}': use one of {sorted(MATERIAL_PRESETS)} or pass a "
            "PaperMaterial(...) with thickness, density, young, poisson, tensile_strength, "
            "strain_at_break, yield_strain, damping, friction"
        ) from None
