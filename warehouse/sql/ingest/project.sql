-- rec: the profile's view of each staged record; the brace placeholders are quoted column names only.
-- Grain: one row per staged record.
create or replace temp table rec as
select
    s.rowid                                  as rec,
    coalesce(g.line_no, s.rowid + 2)         as line_no,
    {id_expr}::varchar                       as raw_id,
    {date_expr}::varchar                     as raw_date,
    [{text_exprs}]::varchar[]                as texts,
    [{code_exprs}]::varchar[]                as codes,
    [{name_exprs}]::varchar[]                as names,
    [{rule_exprs}]::varchar[][]              as rule_inputs
from stage as s
left join good_lines as g on g.rec = s.rowid
