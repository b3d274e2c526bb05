"""DeepLocNet on-device: WiFi RSSI positioning with a LOS/NLOS classifier.

The phone-side runtime is :mod:`deeplocnet.runtime` (numpy only); the rest
(simulator, training, export, benchmarks) are tools around it.
"""

__version__ = "0.1.0"
