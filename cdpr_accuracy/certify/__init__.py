"""Certificates: interval arithmetic, enclosures and existence proofs (docs/method.md §7).

``interval`` (the rounding model, §11), ``interval_cable`` and ``interval_residual``
(the interval model, §2.5, §3, §10), ``slope_hessian`` (§7.5), ``parameter_boxes``
(the coordinates q, §5), ``krawczyk`` and ``point_proofs`` (§7.1), ``enclosure``
(affine branch enclosures and sensitivities, §7.2-§7.6) and ``branch_certifier``
(the step-1 certificates, §6.2).
"""
