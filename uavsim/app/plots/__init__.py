"""Every matplotlib figure: training curves and map previews (``curves``), the study's learning
curves and intervals (``study``), capture against density (``density``). All written atomically.
"""
