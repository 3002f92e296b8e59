"""Visual learning from demonstration (CTRL, §3.4, §3.6.2): demonstration videos, the context
translation model, TRPO on the translated reward, and the CTRL rows of Tables 3.3-3.5."""
