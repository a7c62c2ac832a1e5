-- report_types: the accident types of the batch's new reports, with the first rule (in profile
-- order) that assigned each. Reads rule_hits and rules (rule_no, accident_type, rule). $source.
-- Grain: one row per (source, report_id, accident_type).
insert into report_types (source, report_id, accident_type, rule)
select $source, h.report_id, r.accident_type, arg_min(r.rule, r.rule_no)
from rule_hits as h
join rules as r on r.rule_no = h.rule_no
group by h.report_id, r.accident_type
