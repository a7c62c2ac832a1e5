-- Record which rule columns report_rule_values keeps for batch $batch_id ($columns).
update batches set rule_columns = $columns::varchar[] where batch_id = $batch_id
