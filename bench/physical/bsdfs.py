"""BSDFs for the physical side: a normalised modified Phong, and GL's equation as a BSDF.

Mitsuba's ``eval`` returns f(wi, wo) * cos(theta_o), with wi towards the
viewer and wo towards the light, both in the local shading frame (n = +z).
Each ``pdf`` is exactly the density of directions its ``sample`` produces, so
the mean sample weight is the integral of ``eval`` (``tests/test_bsdfs.py``).

``modphong`` (Lafortune & Willems 1994, "Using the modified Phong reflectance
model for physically based rendering"):

    f(wi, wo) = kd / pi + ks (s + 2) / (2 pi) * L(r . wo),   r = reflect(wi) about n,
    L(c) = c^s for c > 0, 0 for c <= 0 (for every s >= 0, s = 0 included).

L is the paper's clamped cos^s alpha, zero where r . wo <= 0 also at s = 0
(the limit s -> 0+), not GL's 0^0 = 1: L must vanish where the sampler about r
cannot reach.  With 0^0 = 1 the s = 0 lobe would be ks / pi on the whole
hemisphere, which no sampler about r produces, and the mean sample weight would
fall short of the albedo (tested at s = 0 in ``tests/test_bsdfs.py``).  The
limit also keeps the BRDF continuous in s.  At s = 0 the lobe is ks / pi on
the half-sphere around r, of albedo ks (1 + cos theta_i) / 2.  The
(s + 2) / (2 pi) factor makes the lobe's albedo at normal incidence exactly ks
for every s (r = n: the integral of cos^s cos over the hemisphere is
2 pi / (s + 2)) and smaller elsewhere, where part of the lobe falls below the
horizon; so kd + ks <= 1 conserves energy.  The BRDF is symmetric in wi and wo
(r . wo = wi . reflect(wo)): reciprocal.  It is two-sided: a ray reaching the
back of a surface sees the mirrored frame.
Sampling picks the diffuse or the specular lobe with probability proportional
to their mean albedos and samples it exactly: cosine-weighted hemisphere,
and cos(alpha) = u^(1 / (s + 1)) around r (pdf (s + 1) / (2 pi) L(cos alpha)),
so the variance stays bounded at high shininess.

``glexact`` is OpenGL's per-light equation written as a BRDF, used only to
prove that the GL and Mitsuba sides see the same lights:

    f(wi, wo) = Kd / pi + Ks (n . h)^s / (pi cos theta_o),     h = normalize(wi + wo)

(or (reflect(-wo, n) . wi)^s with ``specular = 'phong'``), gated like GL on
n . wo > 0, with GL's 0^0 = 1 (at s = 0 the highlight is Ks wherever n . wo > 0).
A point light of intensity pi * L at distance d then returns
Kd L cos(theta_o) / d^2 + Ks L (n . h)^s / d^2: the GL terms with
attenuation 1/d^2 and a local viewer.  It is neither reciprocal nor energy
conserving (its specular albedo is 2 Ks at s = 0), which is the point of the
comparison.  Its sampler mixes the cosine hemisphere (diffuse) with the
uniform hemisphere (specular, by the albedos' means): cosine sampling alone
gives the highlight weight Ks (n . h)^s / cos(theta_o), of infinite variance
at the horizon; the uniform part bounds it by 2 Ks / p_specular.

Both have a diffuse component (0) and a glossy one (1), and ``eval`` honours
the context's type mask, as Mitsuba's own BSDFs do: a context of
``DiffuseReflection`` (or ``GlossyReflection``) evaluates that lobe alone, so
one scene gives each lobe's direct light in one trace.

``bsdf_classes()`` makes both for the active variant;
``bench.physical.mapping.register_plugins`` registers them.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from bench.laws import gl_power


def _rgb(props: mi.Properties, key: str, default: float) -> list[float]:
    v = props.get(key, [default] * 3)
    if isinstance(v, (int, float)):
        v = [v] * 3
    return [float(v[0]), float(v[1]), float(v[2])]


def _p_specular(kd: list[float], ks: list[float]) -> float:
    """Probability of sampling the specular lobe: its share of the mean albedos (0 for a black material)."""
    kd_mean, ks_mean = sum(kd) / 3.0, sum(ks) / 3.0
    return ks_mean / (kd_mean + ks_mean) if kd_mean + ks_mean > 0 else 0.0


def _lobes(ctx: mi.BSDFContext) -> tuple[bool, bool]:
    """(diffuse, specular): which lobes ``ctx`` asks ``eval`` for (plain Python: one kernel per choice)."""
    return ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0), ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)


def _set_flags(bsdf: mi.BSDF) -> None:
    """A diffuse and a glossy reflection component, on both sides."""
    sides = mi.BSDFFlags.FrontSide | mi.BSDFFlags.BackSide
    bsdf.m_components = [mi.BSDFFlags.DiffuseReflection | sides, mi.BSDFFlags.GlossyReflection | sides]
    bsdf.m_flags = bsdf.m_components[0] | bsdf.m_components[1]


def bsdf_classes() -> tuple[type, type]:
    """(ModifiedPhong, GLExact) for the active variant (a Mitsuba class derives from one variant's base)."""
    two_lobes = _two_lobes_class()
    return _modified_phong_class(two_lobes), _gl_exact_class(two_lobes)


def _two_lobes_class() -> type:
    """What both BSDFs share, on the active variant's ``mi.BSDF``."""

    class _TwoLobes(mi.BSDF):
        """What both BSDFs share: a diffuse and a specular albedo, exposed to ``mi.traverse``."""

        kd: mi.Color3f
        ks: mi.Color3f

        def traverse(self, callback: mi.TraversalCallback) -> None:
            callback.put("diffuse", self.kd, mi.ParamFlags.NonDifferentiable)
            callback.put("specular", self.ks, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys: list[str]) -> None:
            pass

        def _read_lobes(self, props: mi.Properties, name: str, shininess: float) -> None:
            """``diffuse`` kd, ``specular`` ks, ``shininess`` s (>= 0), the specular lobe's sampling share, flags."""
            kd, ks = _rgb(props, "diffuse", 0.5), _rgb(props, "specular", 0.0)
            self.kd, self.ks = mi.Color3f(*kd), mi.Color3f(*ks)
            self.shininess = float(props.get("shininess", shininess))
            if self.shininess < 0:
                raise ValueError(f"{name}: shininess must be >= 0, got {self.shininess}")
            self.p_specular = _p_specular(kd, ks)
            _set_flags(self)

        # Mitsuba's entry points, once; each BSDF supplies _value (eval), _density (pdf) and _sample.
        def eval(
            self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active: mi.Bool | bool = True
        ) -> mi.Spectrum:
            return self._value(_lobes(ctx), si, wo, active)

        def pdf(
            self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active: mi.Bool | bool = True
        ) -> mi.Float:
            return self._density(si, wo, active)

        def eval_pdf(
            self, ctx: mi.BSDFContext, si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active: mi.Bool | bool = True
        ) -> tuple[mi.Spectrum, mi.Float]:
            return self._value(_lobes(ctx), si, wo, active), self._density(si, wo, active)

        def sample(
            self,
            ctx: mi.BSDFContext,
            si: mi.SurfaceInteraction3f,
            sample1: mi.Float,
            sample2: mi.Point2f,
            active: mi.Bool | bool = True,
        ) -> tuple[mi.BSDFSample3f, mi.Spectrum]:
            return self._sample(si, sample1, sample2, active)

        @staticmethod
        def _sampled(
            wo: mi.Vector3f, pdf: mi.Float, value: mi.Spectrum, pick_specular: mi.Bool, active: mi.Bool | bool
        ) -> tuple[mi.BSDFSample3f, mi.Spectrum]:
            """The BSDF sample of direction ``wo`` from the lobe picked, and its weight value / pdf."""
            bs = dr.zeros(mi.BSDFSample3f)
            bs.wo = wo
            bs.pdf = pdf
            bs.eta = 1.0
            bs.sampled_type = mi.UInt32(
                dr.select(pick_specular, int(mi.BSDFFlags.GlossyReflection), int(mi.BSDFFlags.DiffuseReflection))
            )
            bs.sampled_component = dr.select(pick_specular, mi.UInt32(1), mi.UInt32(0))
            ok = active & (pdf > 0)
            return bs, mi.Spectrum(dr.select(ok, value / dr.select(ok, pdf, 1.0), 0.0))

    return _TwoLobes


def _modified_phong_class(two_lobes: type) -> type:
    """``ModifiedPhong`` on ``two_lobes`` (module docstring)."""

    class ModifiedPhong(two_lobes):
        """Energy-normalised modified Phong: ``diffuse`` kd, ``specular`` ks, ``shininess`` s (>= 0)."""

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self._read_lobes(props, "modphong", 1.0)

        @staticmethod
        def _frame_side(si: mi.SurfaceInteraction3f, wo: mi.Vector3f) -> tuple[mi.Vector3f, mi.Vector3f, mi.Bool]:
            """Mirror the frame when the viewer is behind the surface (two-sided)."""
            flip = si.wi.z < 0
            wi = mi.Vector3f(si.wi.x, si.wi.y, dr.select(flip, -si.wi.z, si.wi.z))
            wo = mi.Vector3f(wo.x, wo.y, dr.select(flip, -wo.z, wo.z))
            return wi, wo, flip

        def _eval_pdf(
            self, wi: mi.Vector3f, wo: mi.Vector3f, active: mi.Bool | bool, lobes: tuple[bool, bool] = (True, True)
        ) -> tuple[mi.Spectrum, mi.Float]:
            s = self.shininess
            cos_alpha = dr.dot(mi.Vector3f(-wi.x, -wi.y, wi.z), wo)
            # L(r . wo): zero where r . wo <= 0 also at s = 0, where the sampler about r reaches nothing.
            lobe = dr.select(cos_alpha > 0, gl_power(dr.maximum(cos_alpha, 0.0), s), 0.0)
            valid = active & (wi.z > 0) & (wo.z > 0)
            cos_o = dr.maximum(wo.z, 0.0)
            diffuse, specular = lobes
            f_diffuse, f_specular = self.kd * dr.inv_pi, self.ks * ((s + 2.0) * 0.5 * dr.inv_pi) * lobe
            f = f_diffuse + f_specular if diffuse and specular else f_diffuse if diffuse else f_specular
            value = dr.select(valid, f * cos_o, 0.0) if diffuse or specular else mi.Spectrum(0.0)
            pdf = (1.0 - self.p_specular) * cos_o * dr.inv_pi + self.p_specular * (s + 1.0) * 0.5 * dr.inv_pi * lobe
            return value, dr.select(valid, pdf, 0.0)

        def _value(self, lobes: tuple[bool, bool], si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active) -> mi.Spectrum:
            wi, wo, _ = self._frame_side(si, wo)
            return self._eval_pdf(wi, wo, active, lobes)[0]

        def _density(self, si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active: mi.Bool | bool) -> mi.Float:
            wi, wo, _ = self._frame_side(si, wo)
            return self._eval_pdf(wi, wo, active)[1]

        def _sample(self, si: mi.SurfaceInteraction3f, sample1: mi.Float, sample2: mi.Point2f, active) -> tuple:
            wi, _, flip = self._frame_side(si, mi.Vector3f(0.0, 0.0, 1.0))
            s = self.shininess
            pick_specular = sample1 < self.p_specular
            wo_diffuse = mi.warp.square_to_cosine_hemisphere(sample2)
            # Around the mirror direction r: cos(alpha) = u^(1/(s+1)), uniform azimuth.
            cos_a = dr.power(dr.maximum(sample2.x, 1e-30), 1.0 / (s + 1.0))
            sin_a = dr.safe_sqrt(1.0 - cos_a * cos_a)
            phi = 2.0 * dr.pi * sample2.y
            local = mi.Vector3f(sin_a * dr.cos(phi), sin_a * dr.sin(phi), cos_a)
            wo_specular = mi.Frame3f(mi.Vector3f(-wi.x, -wi.y, wi.z)).to_world(local)
            wo = dr.select(pick_specular, wo_specular, wo_diffuse)
            value, pdf = self._eval_pdf(wi, wo, active)
            return self._sampled(mi.Vector3f(wo.x, wo.y, dr.select(flip, -wo.z, wo.z)), pdf, value, pick_specular,
                                 active)  # fmt: skip

        def to_string(self) -> str:
            return f"ModifiedPhong[shininess={self.shininess}]"

    return ModifiedPhong


def _gl_exact_class(two_lobes: type) -> type:
    """``GLExact`` on ``two_lobes`` (module docstring)."""

    class GLExact(two_lobes):
        """GL's lighting equation as a BRDF (see the module docstring); proof of equivalence only."""

        def __init__(self, props: mi.Properties) -> None:
            super().__init__(props)
            self._read_lobes(props, "glexact", 0.0)
            self.model = props.get("specular_model", "blinn")
            if self.model not in ("blinn", "phong"):
                raise ValueError(f"glexact: specular_model must be 'blinn' or 'phong', got {self.model!r}")

        def _value(self, lobes: tuple[bool, bool], si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active) -> mi.Spectrum:
            wi = si.wi
            n_dot_l = wo.z
            if self.model == "blinn":
                cos_spec = dr.normalize(wi + wo).z
            else:
                cos_spec = dr.dot(mi.Vector3f(-wo.x, -wo.y, wo.z), wi)
            spec = gl_power(dr.maximum(cos_spec, 0.0), self.shininess)
            lit = active & (n_dot_l > 0)  # GL's gate: no diffuse or highlight from behind
            diffuse, specular = lobes
            f_diffuse, f_specular = self.kd * (n_dot_l * dr.inv_pi), self.ks * (spec * dr.inv_pi)
            value = f_diffuse + f_specular if diffuse and specular else f_diffuse if diffuse else f_specular
            return dr.select(lit, value, 0.0) if diffuse or specular else mi.Spectrum(0.0)

        def _density(self, si: mi.SurfaceInteraction3f, wo: mi.Vector3f, active: mi.Bool | bool) -> mi.Float:
            # The mixture of cosine (diffuse) and uniform (specular) hemisphere sampling: both cover n . wo > 0.
            p = self.p_specular
            return dr.select(active & (wo.z > 0), (1.0 - p) * wo.z * dr.inv_pi + p * 0.5 * dr.inv_pi, 0.0)

        def _sample(self, si: mi.SurfaceInteraction3f, sample1: mi.Float, sample2: mi.Point2f, active) -> tuple:
            pick_specular = sample1 < self.p_specular
            wo = dr.select(
                pick_specular,
                mi.warp.square_to_uniform_hemisphere(sample2),
                mi.warp.square_to_cosine_hemisphere(sample2),
            )
            value = self._value((True, True), si, wo, active)
            return self._sampled(wo, self._density(si, wo, active), value, pick_specular, active)

        def to_string(self) -> str:
            return f"GLExact[{self.model}, shininess={self.shininess}]"

    return GLExact


def blinn_to_phong_exponent(shininess: float) -> float:
    """Phong exponent whose lobe matches Blinn's (n . h)^s near the highlight.

    With the viewer on the mirror direction's cone, the angle between n and h is
    half the angle alpha between r and v, and cos(alpha / 2)^4 = cos(alpha) to
    second order, so (n . h)^s ~ (r . v)^(s / 4).
    """
    return shininess / 4.0
