# `make two-hosts`: suture master and suture slave at 200 Hz in two network namespaces joined by a
# veth pair, netem on the link, inside the QEMU guest of `make hil` (tools/two_hosts.sh,
# docs/deploy.md "Two hosts"). Figures to $(BUILD)/bench/two_hosts.json.
.PHONY: two-hosts
two-hosts: check-deps
	@$(MAKE) --no-print-directory -j$(JOBS) $(SUTURE) msgs-gen
	@tools/two_hosts.sh $(BUILD)
