"""CBERB spinning-beam rate sensor: physics model, ROS 2 nodes and bag tools."""

__version__ = "0.5.0"
