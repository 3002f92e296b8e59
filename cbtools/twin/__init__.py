"""Process-level digital twin (dissertation Ch. 4): a virtual KUKA and a physical one kept
in step over MQTT or TwinCAT ADS, recorded to MCAP, and the twin-vs-physical analysis."""
