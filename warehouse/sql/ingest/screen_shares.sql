-- Per screened type, the share of the new records among the first $sample of classified that its screen
-- (rule_screen.sql fragments) lets through; ingest._rare groups the rare ones. Only the speed of
-- insert_types.sql depends on it, never which types it assigns. Brace placeholder shares
-- (in braces below): `avg((<screen>)::int)` per screened type. Grain: one row.
select {shares}
from classified
where status = 'new' and rowid < $sample
