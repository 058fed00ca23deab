"""CA2T-Net: the network, its losses, training (`ca2t train`), the RandMot / FreqMot baselines,
evaluation (`ca2t evaluate`) and the `Predictor` the add-on and evaluation use.

torch is imported only inside this package.
"""
