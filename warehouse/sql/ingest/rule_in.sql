-- rule_hits from an "in" rule ($i, over the fields at positions $idx): a rule column's value (trimmed, upper-cased) is in $values.
-- Grain: one row per new report the rule fires for.
insert into rule_hits
select report_id, $i
from classified
where status = 'new'
  and list_has_any($values, list_transform(list_select(fields, $idx), lambda v: upper(trim(v))))
