"""The paper's Stewart platform, in one folder: ``kinematics.py`` (Eq. 13 leg lengths, the Eq. 18
inverse Jacobian, numerical FK, leg-space statics, MuJoCo-free), ``env.py`` (``TargetTrack-Stewart-v0``:
keywords, gains, model, hooks, record) and ``model.xml`` (its MJCF)."""
