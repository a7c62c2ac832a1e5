-- Drop one batch ($batch_id): the types, rule values and products of its reports, its reports, its quarantine
-- rows and the batch row itself. Statements run in this order inside one transaction (they are
-- split on the ';' that ends each). Reports that later batches counted as duplicates of this
-- batch's reports go with it: re-ingest their file to load them again.
delete from report_types as t
using reports as r
where r.batch_id = $batch_id and t.source = r.source and t.report_id = r.report_id;

delete from report_rule_values as v
using reports as r
where r.batch_id = $batch_id and v.source = r.source and v.report_id = r.report_id;

delete from report_products as p
using reports as r
where r.batch_id = $batch_id and p.source = r.source and p.report_id = r.report_id;

delete from reports where batch_id = $batch_id;

delete from quarantine where batch_id = $batch_id;

delete from batch_fields where batch_id = $batch_id;

delete from batches where batch_id = $batch_id;
