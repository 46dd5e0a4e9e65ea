"""Monte-Carlo checks of the paper's theory with our CANN (``htnn theory``).

One module per result: ``ann`` (Prop. ``prop:ann_unbiased_2d_main``), ``cann_bv``
(Prop. ``prop:cann_bv_2d_main``, kappa-bar, chi_AC), ``fusion`` (Thm. ``thm:optimal_lambda_main``),
``continuous`` (Eqs. ``eq:ct_bias_variance_result``-``eq:ct_lambda_star``), ``remote``
(Eq. ``eq:remote_peak_pull`` and Eq. ``eq:estimation_fusion_stable_tracking``); ``report`` runs them.
"""

from htnn.theory.report import main, run_all

__all__ = ["main", "run_all"]
