"""The jobs of :func:`silowf.discharge.analyse`, one module each: :mod:`.smoothing` (the Bartlett window and the
flow rate) and :mod:`.steps` (cleaning the series, the discharge's extent, the window, transients, the initial
and peak flow rates and the classification). :mod:`silowf.discharge` composes them and is the public face."""
