"""The paper's PUMA 560, in one folder: ``kinematics.py`` (Table 4 FK, the Eq. 9 Jacobian, ``g(q)``,
MuJoCo-free), ``env.py`` (``TargetTrack-PUMA-v0``: keywords, gains, model, hooks, record) and
``model.xml`` (its MJCF)."""
