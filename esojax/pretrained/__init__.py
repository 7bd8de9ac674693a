"""Pretrained estimators shipped with esojax: one directory per plant."""
