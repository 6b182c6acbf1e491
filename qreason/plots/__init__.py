"""Every figure qreason draws: models, plans, trajectories, learning curves.

Each ``*_figure`` function returns a :class:`matplotlib.figure.Figure` made without pyplot, so
importing these modules never chooses a matplotlib backend for the session (a notebook keeps its
own); each ``plot_*`` function draws the same figure to a file, atomically.
"""
