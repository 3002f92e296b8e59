"""The paper's protocol (stage lfd-experiment, §3.6.1, Tables 3.4 and 3.5): phase 1 and phase 2
end to end (`experiment`), and the report (`tables`) that prints Tables 3.3-3.5, the CTRL
rows read from run-ctrl and translate logs.
"""
