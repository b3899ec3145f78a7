"""One path per sample, its light split into the physical terms as it is traced.

``trace_terms`` is a unidirectional path tracer (Mitsuba's ``path``: next-event
estimation with multiple importance sampling, the power heuristic, Russian
roulette after ``RR_DEPTH`` vertices) that sorts what each path gathers by
where it comes from:

* the GL lights (delta lights) at the first vertex: left out, because
  ``render_terms`` renders them exactly, one light at a time at the pixel
  centre;
* ``ambient``: the environment at the first vertex, reached by the
  BSDF-sampled direction alone (for a constant environment the BSDF's own
  sampling is nearly noiseless: its weight is the albedo; next-event samples
  of the environment would only add noise there);
* ``indirect``: everything else: area emitters at the first vertex (their
  next-event samples come from the scene's emitter sampler, keeping only area
  emitters there), and every light at the second vertex and beyond, with
  next-event estimation and MIS as usual.

So the full image is emission + exact direct light + ambient + indirect, each
sample's ambient and indirect come from one trace, and no term is a
difference of two noisy renders.  The trace also returns the first BSDF
sample's weight (``albedo``): times a constant environment A, it is the
environment as the visible surface would reflect it with nothing in the way,
from the same draws as ``ambient`` (the error ladder's occlusion rung), and
the part of ``indirect`` that is the area emitters' direct light at the first
vertex, both strategies (the ladder's area-light rung).  Each strategy's MIS weight uses the pdf
of the strategies that actually sample that light at that vertex, so every
term is unbiased.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

RR_DEPTH = 5  # Mitsuba's default: Russian roulette from the sixth vertex on


def _power_heuristic(a: mi.Float, b: mi.Float) -> mi.Float:
    a2 = a * a
    return dr.select(a > 0, a2 / (a2 + b * b), 0.0)


@dr.syntax
def trace_terms(
    scene: mi.Scene, sampler: mi.Sampler, ray: mi.RayDifferential3f, max_depth: int
) -> tuple[mi.Spectrum, mi.Spectrum, mi.Spectrum, mi.Spectrum]:
    """(ambient, indirect) radiance along ``ray``, the first BSDF sample's weight and the part of ``indirect``
    that is the area emitters' direct light at the first vertex (``area_direct``), one path per lane."""
    ctx = mi.BSDFContext()
    ray = mi.Ray3f(ray)
    depth = mi.UInt32(0)
    beta = mi.Spectrum(1.0)
    ambient = mi.Spectrum(0.0)
    indirect = mi.Spectrum(0.0)
    area_direct = mi.Spectrum(0.0)
    albedo = mi.Spectrum(0.0)
    active = mi.Bool(True)
    si_prev = dr.zeros(mi.SurfaceInteraction3f)
    bsdf_pdf_prev = mi.Float(1.0)
    bsdf_delta_prev = mi.Bool(True)

    # At the first vertex only area emitters count: with none, its next-event sample would be thrown away.
    first_nee = any(mi.has_flag(e.flags(), mi.EmitterFlags.Surface) for e in scene.emitters())

    while dr.hint(active, max_iterations=max_depth, label="trace_terms"):
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.All, coherent=depth == 0)
        bsdf = si.bsdf(ray)
        first = depth == 0

        # Light reached by the previous vertex's BSDF sample (none at the first vertex: emission is its own term).
        ds = mi.DirectionSample3f(scene, si=si, ref=si_prev)
        from_first_to_env = (depth == 1) & ~si.is_valid()
        # The first vertex samples the environment by its BSDF alone (MIS weight 1), the others by both.
        pdf_light = scene.pdf_emitter_direction(si_prev, ds, active & ~bsdf_delta_prev & ~from_first_to_env)
        mis = dr.select(bsdf_delta_prev | from_first_to_env, 1.0, _power_heuristic(bsdf_pdf_prev, pdf_light))
        emitted = beta * mis * ds.emitter.eval(si, active & ~first)
        ambient += dr.select(from_first_to_env, emitted, 0.0)
        indirect += dr.select(from_first_to_env, 0.0, emitted)
        area_direct += dr.select((depth == 1) & ~from_first_to_env, emitted, 0.0)  # an emitter hit from the first

        active_next = active & si.is_valid() & (depth + 1 < max_depth)
        draw_em = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        active_em = draw_em & (~first | first_nee)

        # The BSDF sample first (max_depth >= 2: every first vertex that sees a surface samples it).
        bs, weight = bsdf.sample(ctx, si, sampler.next_1d(active_next), sampler.next_2d(active_next), active_next)
        albedo += dr.select(first & active_next, weight, 0.0)

        # One emitter sampled from them all; at the first vertex only area emitters count.  Its draws are taken
        # wherever the BSDF is smooth, traced or not, so the sample streams do not depend on first_nee.
        ds_em, weight_em = scene.sample_emitter_direction(si, sampler.next_2d(draw_em), True, active_em)
        infinite = mi.has_flag(ds_em.emitter.flags(), mi.EmitterFlags.Infinite)
        keep = active_em & (ds_em.pdf != 0) & (~first | (~ds_em.delta & ~infinite))
        value_em, bsdf_pdf_em = bsdf.eval_pdf(ctx, si, si.to_local(ds_em.d), keep)
        mis_em = dr.select(ds_em.delta, 1.0, _power_heuristic(ds_em.pdf, bsdf_pdf_em))
        nee = dr.select(keep, beta * mis_em * value_em * weight_em, 0.0)
        indirect += nee
        area_direct += dr.select(first, nee, 0.0)  # at the first vertex only area emitters are kept

        # Continue the path.
        ray = si.spawn_ray(si.to_world(bs.wo))
        beta *= weight
        si_prev = si
        bsdf_pdf_prev = bs.pdf
        bsdf_delta_prev = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)

        beta_max = dr.max(beta)
        active_next &= beta_max != 0
        rr_prob = dr.minimum(beta_max, 0.95)
        rr_active = depth >= RR_DEPTH
        beta[rr_active] *= dr.rcp(rr_prob)
        active_next &= ~rr_active | (sampler.next_1d(active_next) < rr_prob)
        depth += 1
        active = active_next

    return ambient, indirect, albedo, area_direct
