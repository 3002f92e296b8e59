"""Visual learning from demonstration (CTRL, §3.4, §3.6.2): demonstration videos, the context
translation model, TRPO on the translated reward, and the CTRL rows of Tables 3.3-3.5.

Methods (subpackages, each with config.py and stages.py): `videos` (render-demos, make-scenes),
`translation` (train-ctrl, translate) and `policy` (train-policy, run-ctrl). Shared: `names`
(topics and types), `checks` (views, scene limits); `commands` registers the CLI. From
cbtools.lfd it uses the cell's expert, the demonstrations' log IO, execution and scoring, and
the report's Table 3.3 text; lfd reads CTRL's logs, never its code.
"""
