"""Pictures of flights: GIF/MP4 recordings and what a flight flies (``video``), and flying one live
in a window (``live``).
"""
