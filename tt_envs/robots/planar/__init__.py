"""The planar 3-link arm, in one folder: ``kinematics.py`` (FK, Eq. 9-style Jacobian, ``g(q)``,
MuJoCo-free), ``env.py`` (``TargetTrack-Planar-v0``: keywords, gains, model, hooks, record) and
``model.xml`` (its MJCF)."""
