"""The networks: CA2T-Net and the joint critic, their losses, training and evaluation.

Owns the network (``network``), its losses (``losses``), ``ca2t train`` (``train``), the joint
critic and ``ca2t train-critic`` (``critic``, ``critic_train``), the RandMot / FreqMot baselines
(``baselines``), the metric definitions (``metrics``), ``ca2t evaluate`` (``evaluate``),
``ca2t calibrate`` (``calibrate``: the answers' confidence fitted on evaluate's per-sample lines)
and the ``Predictor`` the add-on, the headless commands and evaluation use (``predictor``).

May import: every stage below it (``geometry``, ``formats``, ``data``, ``refinement``), ``errors``,
``config``. torch is imported only inside this package.
"""
