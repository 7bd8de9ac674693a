"""Pretrained estimators shipped with esojax: one directory per plant."""

# Data only: the estimators are read by :func:`esojax.load_estimator`.
__all__: list[str] = []
