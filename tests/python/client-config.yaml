# openapi-python-client settings for the generated test client.
project_name_override: slopedem-client
package_name_override: slopedem_client
